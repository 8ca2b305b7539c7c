"""Hand variants from plain configuration, the parallel-grasp geometry and the lease rules."""

from __future__ import annotations

import math

import pytest

from firmware_sim.assembly.variants import ConfigError, HandConfig, as_config
from firmware_sim.firmware.main.grasp import (
    L0_MM,
    OPPOSED_GAP_MM,
    GraspNotPossible,
    closing_angle_deg,
    posture_for,
)
from firmware_sim.firmware.main.lease import ControlLease
from protocol.host import LeaseRole, Posture, ProductType


def test_3f_is_the_default_and_2f_has_two_slots() -> None:
    three = HandConfig()
    assert three.product is ProductType.HAND_3F and three.finger_slots == (1, 2, 3)
    assert three.palm_module == "palm"
    two = as_config("2F")
    assert two.product is ProductType.HAND_2F and two.finger_slots == (1, 2)
    assert two.palm_module == "knuckle"


def test_config_round_trips_through_json_and_rejects_bad_values() -> None:
    cfg = HandConfig(variant="3f", plugged=(1, 3), report_rate_hz=30)
    again = HandConfig.from_json(cfg.to_json())
    assert again == cfg and again.plugged_slots == (1, 3)
    with pytest.raises(ConfigError, match="unknown hand variant"):
        HandConfig(variant="4f")
    with pytest.raises(ConfigError, match="never reports faster"):
        HandConfig(report_rate_hz=61)
    with pytest.raises(ConfigError, match="do not exist"):
        HandConfig(variant="2f", plugged=(3,))
    with pytest.raises(ConfigError, match="unknown hand config key"):
        HandConfig.from_dict({"variant": "3f", "fingers": 3})
    with pytest.raises(ConfigError, match="not valid JSON"):
        HandConfig.from_json("{")


def test_parallel_grasp_geometry() -> None:
    # Fully open (q0 = 0): the fingers stand at the base gap; the 200 mm vendor limit is reachable.
    assert closing_angle_deg(OPPOSED_GAP_MM, OPPOSED_GAP_MM) == 0.0
    q0 = closing_angle_deg(OPPOSED_GAP_MM, 40.0)
    assert OPPOSED_GAP_MM - 2 * L0_MM * math.sin(math.radians(q0)) == pytest.approx(40.0)
    assert -90.0 <= closing_angle_deg(OPPOSED_GAP_MM, 200.0) < 0
    with pytest.raises(GraspNotPossible, match="out of reach"):
        closing_angle_deg(80.0, 195.0)
    with pytest.raises(GraspNotPossible, match="does not have"):
        posture_for(Posture.THREE_FINGERS, (1, 2))
    assert posture_for(Posture.TWO_FINGERS, (1, 2)).fingers == (1, 2)


def test_lease_rules() -> None:
    changes: list[tuple[object, object]] = []
    lease: ControlLease[str] = ControlLease(lambda old, new: changes.append((old, new)))
    assert lease.may_command("a") and lease.role("a") is LeaseRole.NONE
    lease.give("a")
    assert lease.role("a") is LeaseRole.HOLDER and lease.role("b") is LeaseRole.OTHER
    assert not lease.may_command("b")
    assert not lease.drop("b") and lease.drop("a")
    assert changes == [(None, "a"), ("a", None)]
