"""What ``dorahand plan`` lists and draws: one entry per distinct grasp, fingers labelled."""

from __future__ import annotations

from pathlib import Path

from host_sdk.cli import main as cli_main
from host_sdk.services.planning import parse_polygon, plan_grasps
from host_sdk.services.planning.plot import plans_figure

SQUARE = "0,0 40,0 40,40 0,40"


def test_a_symmetric_outline_lists_each_grasp_once() -> None:
    result = plan_grasps(parse_polygon(SQUARE), 0.55, 10, "exact")
    every = result.plans(5, reachable_only=True)
    keys = [p.congruence_key() for p in every]
    assert len(set(keys)) < len(keys)  # the square's rotations score alike
    distinct = result.plans(5, reachable_only=True, distinct=True)
    assert len({p.congruence_key() for p in distinct}) == len(distinct) == 5
    assert distinct[0].rank == every[0].rank  # the best stays first


def test_the_cli_lists_distinct_grasps(capsys, tmp_path: Path) -> None:
    assert cli_main(["plan", "--polygon", SQUARE, "--top", "5"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("#")]
    scores = [line.split("left=")[0].split(maxsplit=1)[1] for line in rows]
    assert len(rows) == 5 and len(set(scores)) == 5


def test_the_drawing_labels_each_contact_with_its_finger() -> None:
    result = plan_grasps(parse_polygon(SQUARE), 0.55, 10, "exact")
    plans = result.plans(3, reachable_only=True, distinct=True)
    fig = plans_figure(result, plans)
    for ax, plan in zip(fig.axes, plans, strict=True):
        labels = sorted(t.get_text() for t in ax.texts)
        assert labels == sorted(plan.fingers) == ["left", "middle", "right"]
