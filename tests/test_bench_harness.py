"""The benchmark harness: registry, ratio orientation, table and JSON shapes."""

import json

import pytest

from tools import bench
from tools.benchkit import Figure, Measurement, Result


def _result(value: float, baseline: float | None, higher: bool) -> Result:
    fig = Figure("x", "u", higher, lambda: Measurement(value, baseline))
    return Result(fig, fig.run(), 0.0)


def test_ratio_above_one_means_better_than_baseline() -> None:
    assert _result(200.0, 100.0, higher=True).ratio == pytest.approx(2.0)
    assert _result(0.05, 0.5, higher=False).ratio == pytest.approx(10.0)
    assert _result(1.0, None, higher=True).ratio is None


def test_json_output_has_the_documented_shape(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--list"]) == 0
    names = [line.split("\t")[0] for line in capsys.readouterr().out.splitlines() if line]
    if not names:
        pytest.skip("no figures registered yet")
    assert bench.main(["--json", "--only", names[0]]) == 0
    doc = json.loads(capsys.readouterr().out)
    entry = doc["figures"][names[0]]
    assert set(entry) >= {"value", "unit", "baseline", "ratio"}


def test_unknown_figure_is_a_usage_error() -> None:
    with pytest.raises(SystemExit) as exc:
        bench.main(["--only", "no_such_figure"])
    assert exc.value.code == 2
