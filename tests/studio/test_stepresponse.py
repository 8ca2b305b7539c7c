"""Step-response metrics against a second-order system's closed-form figures (Ogata §5-3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from host_sdk.studio.serialize import contact_fraction
from host_sdk.studio.stepresponse import step_metrics

ZETA, WN = 0.4, 12.0  # damping ratio, natural frequency (rad/s)
WD = WN * math.sqrt(1 - ZETA**2)


def second_order(t: np.ndarray) -> np.ndarray:
    """Unit step response of ωn²/(s² + 2ζωn s + ωn²)."""
    phi = math.acos(ZETA)
    return 1 - np.exp(-ZETA * WN * t) / math.sqrt(1 - ZETA**2) * np.sin(WD * t + phi)


def test_second_order_figures_match_the_closed_form() -> None:
    t = np.arange(0.0, 3.0, 0.001)
    y0, target = 10.0, 30.0
    y = y0 + (target - y0) * second_order(t)
    m = step_metrics(list(t), list(y), t0=0.0, y0=y0, target=target)
    overshoot = 100 * math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA**2))
    assert m.overshoot_pct == pytest.approx(overshoot, abs=0.01)
    assert m.peak_time_s == pytest.approx(math.pi / WD, abs=0.001)
    f = lambda x, lv: float(second_order(np.array([x]))[0]) - lv  # noqa: E731
    rise = brentq(f, 0.0, 0.3, args=(0.9,)) - brentq(f, 0.0, 0.3, args=(0.1,))
    assert m.rise_time_s == pytest.approx(rise, abs=1e-5)
    fine = np.arange(0.0, 3.0, 1e-5)
    outside = np.nonzero(np.abs(second_order(fine) - 1) > 0.02)[0]
    assert m.settling_time_s == pytest.approx(fine[outside[-1]], abs=0.0015)
    assert m.static_error == pytest.approx(0.0, abs=1e-3)
    assert m.step == 20.0


def test_a_response_that_stops_short_has_a_static_error_and_may_never_settle() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    y = 0.9 * (1 - np.exp(-t / 0.05))  # first order, settles at 90 % of a step to 1
    m = step_metrics(list(t), list(y), t0=0.0, y0=0.0, target=1.0)
    assert m.static_error == pytest.approx(0.1, abs=1e-3)
    assert m.settling_time_s is None  # never within 2 % of the target
    assert m.rise_time_s is None  # never reached 90 %
    assert m.overshoot_pct == 0.0
    assert m.peak_time_s is None  # no overshoot, no peak


def test_samples_before_the_step_and_nan_are_ignored() -> None:
    t = [-0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4]
    y = [5.0, float("nan"), 0.0, 0.5, 1.0, 1.0, 1.0]
    m = step_metrics(t, y, t0=0.0, y0=0.0, target=1.0)
    assert m.rise_time_s == pytest.approx(0.16)  # 10 % at 0.02 s, 90 % at 0.18 s
    assert m.settling_time_s == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("t", "y", "target", "match"),
    [
        ([0.0, 0.1], [0.0, 1.0], 1.0, "only 2 samples"),
        ([0.0, 0.1, 0.2], [0.0, 0.0, 0.0], 0.0, "the step is zero"),
        ([0.0, 0.1, 0.2], [0.0, 0.0], 1.0, "3 times but 2 values"),
    ],
)
def test_bad_recordings_are_refused_with_a_reason(
    t: list[float], y: list[float], target: float, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        step_metrics(t, y, t0=0.0, y0=0.0, target=target)


@settings(max_examples=60, deadline=None)
@given(
    scale=st.floats(-50, 50).filter(lambda a: abs(a) > 0.01),
    offset=st.floats(-100, 100),
)
def test_metrics_do_not_depend_on_units_sign_or_offset(scale: float, offset: float) -> None:
    t = np.arange(0.0, 2.0, 0.005)
    base = step_metrics(list(t), list(second_order(t)), t0=0.0, y0=0.0, target=1.0)
    y = offset + scale * second_order(t)
    m = step_metrics(list(t), list(y), t0=0.0, y0=offset, target=offset + scale)
    assert m.rise_time_s == pytest.approx(base.rise_time_s, abs=1e-9)
    assert m.peak_time_s == pytest.approx(base.peak_time_s, abs=1e-9)
    assert m.overshoot_pct == pytest.approx(base.overshoot_pct, rel=1e-6, abs=1e-6)
    assert m.settling_time_s == pytest.approx(base.settling_time_s, abs=1e-9)
    assert m.static_error == pytest.approx(scale * base.static_error, rel=1e-6, abs=1e-6)


def test_contact_fraction_spans_the_module() -> None:
    assert contact_fraction(0.0, palm=False) == 0.0
    assert contact_fraction(11.0, palm=False) == 0.5  # 22 mm between the struts (hand-spec §3)
    assert contact_fraction(30.0, palm=False) == 1.0
    assert contact_fraction(0.0, palm=True) == 0.5
    assert contact_fraction(-15.0, palm=True) == 0.0
    assert contact_fraction(float("nan"), palm=True) is None
