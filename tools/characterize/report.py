"""The characterization's figures: what is claimed (the seed's and ours), how it is measured, and
the markdown report (docs/characterization.md).

Every measurement is a virtual-time experiment through the host link and the fault API
(:mod:`tools.characterize.drives`, :mod:`tools.characterize.figures`), deterministic for its seed.
The report carries a fingerprint of the sources the figures depend on (their syntax trees, without
comments or docstrings); ``tests/platform/test_characterization.py`` fails when it no longer
matches, so a change to the physics or the control without a regenerated report cannot pass.
"""

from __future__ import annotations

import ast
import hashlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tools.characterize import drives
from tools.characterize import figures as fig

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "characterization.md"
IMG_DIR = ROOT / "docs" / "img"
SEED = 1
"""Every experiment's seed (part tolerances and noise): one seed, one report."""

SOURCES = (
    "firmware_sim/plant",
    "firmware_sim/firmware/control",
    "firmware_sim/firmware/finger/protection.py",
    "firmware_sim/firmware/finger/tuning.py",
    "firmware_sim/peripherals/hbridge.py",
    "firmware_sim/assembly/palm_plant.py",
    "firmware_sim/firmware/pico/tuning.py",
    "tools/characterize",
)
"""What the figures depend on most directly (fingerprinted)."""

_FP_RE = re.compile(r"<!-- fingerprint: ([0-9a-f]{16}) -->")


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            body[0] = ast.Pass()
    return tree


def fingerprint() -> str:
    """A hash of :data:`SOURCES`' syntax trees (comments, docstrings and layout do not count)."""
    h = hashlib.sha256()
    files: list[Path] = []
    for rel in SOURCES:
        p = ROOT / rel
        files.extend(sorted(p.rglob("*.py")) if p.is_dir() else [p])
    for f in files:
        tree = _strip_docstrings(ast.parse(f.read_text(encoding="utf-8")))
        h.update(f.relative_to(ROOT).as_posix().encode())
        h.update(ast.dump(tree, include_attributes=False).encode())
    return h.hexdigest()[:16]


def stored_fingerprint(text: str) -> str | None:
    """The fingerprint a report was written with."""
    m = _FP_RE.search(text)
    return m.group(1) if m else None


@dataclass(frozen=True)
class Figure:
    """One row of the report."""

    name: str
    claim: str
    """The claimed value and where it is claimed (the seed's section, or our doc)."""
    measured: str
    method: str
    passed: bool | None
    """None: not measured by this tool (the row says where it is)."""
    source: str = "seed"
    """``seed`` (the seed / hand-spec), ``ours`` (our docs), ``design`` (a design parameter)."""


@dataclass
class Results:
    """Everything measured (the plots use the raw data)."""

    figures: list[Figure] = field(default_factory=list)
    steps: list[fig.StepResponse] = field(default_factory=list)
    stall_points: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    """Per joint: (load / documented stall torque, advance in 1 s °)."""
    modules: list[fig.ModuleReading] = field(default_factory=list)

    def add(self, *args: object, **kwargs: object) -> None:
        self.figures.append(Figure(*args, **kwargs))  # type: ignore[arg-type]


MODULE_POSITIONS_MM = (0.0, 2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 20.0, 22.0)
MODULE_FORCES_N = (2.0, 5.0, 8.0, 11.0, 14.0, 17.0, 20.0)
FILM_RANGE_N = 10.0
STRUT_SPAN_MM = 22.0


def _within_film_range(r: fig.ModuleReading) -> bool:
    """Both struts' shares within one film's 10 N range (the module's usable envelope)."""
    x = r.position_mm / STRUT_SPAN_MM
    return max(r.force_n * (1.0 - x), r.force_n * x) <= FILM_RANGE_N


def measure(progress: Callable[[str], None] | None = None) -> Results:
    """Run every experiment (about a minute of CPU) and collect the figures."""
    say = progress or (lambda _n: None)
    res = Results()
    # ---- joint speed and position steps
    say("position steps")
    for j in (0, 1):
        res.steps.append(fig.step_response(j, 60.0, seed=SEED))
    s0, s1 = res.steps
    speeds = (s0.mean_speed_dps, s1.mean_speed_dps)
    res.add(
        "joint speed",
        "60–70 °/s design, 70 °/s measured (seed 3.2.1, table 4.1; hand-spec §1)",
        f"{speeds[0]:.1f} / {speeds[1]:.1f} °/s (joint 0 / 1); peak {s0.peak_speed_dps:.1f} / "
        f"{s1.peak_speed_dps:.1f}",
        "60° position step; reported angle, 10 %→90 % of the travel over its time",
        all(63.0 <= v <= 77.0 for v in speeds),
    )
    worst_rep = max(s.final_error_deg for s in res.steps)
    worst_true = max(s.true_error_deg for s in res.steps)
    res.add(
        "position precision",
        "±0.1° (hand-spec §1, Hall sensing)",
        f"reported {worst_rep:.2f}°, true {worst_true:.3f}° from the target after 3 s",
        "60° steps on joints 0 and 1; the plant's true angle alongside",
        worst_rep <= 0.1 and worst_true <= 0.1,
    )
    res.add(
        "60° step overshoot and settling",
        "docs/finger.md",
        f"overshoot {s0.overshoot_deg:.2f}° / {s1.overshoot_deg:.2f}°; inside ±0.1° after "
        f"{s0.settle_s:.2f} / {s1.settle_s:.2f} s",
        "as above (reported angle)",
        max(s0.overshoot_deg, s1.overshoot_deg) <= 0.1 and max(s0.settle_s, s1.settle_s) <= 1.5,
        "ours",
    )
    say("step with a helping load")
    helped = fig.step_response(0, 60.0, seed=SEED, load_nm=0.3)
    res.add(
        "step with 0.3 N·m helping the move (joint 0)",
        "issue 20: was 0.08–0.21° overshoot, 2.1–2.8 s to settle",
        f"overshoot {helped.overshoot_deg:.2f}°, inside ±0.1° after {helped.settle_s:.2f} s, "
        f"true error {helped.true_error_deg:.3f}°",
        "60° step with a constant +0.3 N·m outside torque (fault API)",
        helped.overshoot_deg <= 0.1 and helped.settle_s <= 1.5,
        "ours",
    )
    say("velocity-mode stop")
    stops = (fig.velocity_stop(0, seed=SEED), fig.velocity_stop(1, seed=SEED))
    res.add(
        "range",
        "±90° every joint (hand-spec §1)",
        f"velocity mode at 70 °/s stops at {stops[0]:.2f}° / {stops[1]:.2f}° (true angle)",
        "velocity target +70 °/s from 0° until rest",
        all(abs(s - 90.0) <= 0.1 for s in stops),
    )
    # ---- stall torques
    say("stall torques")
    stall = {}
    for j, ma in ((0, 700.0), (1, 400.0)):
        tau = drives.stall_torque(j, ma)
        pts: list[tuple[float, float]] = []
        for frac in (0.90, 0.95, 0.98, 1.02, 1.05, 1.10):
            pts.append((frac, drives.advance_against(j, ma, frac * tau, seed=SEED)))
        res.stall_points[j] = pts
        stall[j] = drives.measured_stall_torque(j, ma, seed=SEED)
        res.add(
            f"joint {j} stall torque at {ma:.0f} mA",
            f"{tau:.2f} N·m = N·η_f·(k_t·i − τ_c) (docs/finger.md; design parameters)",
            f"{stall[j]:.3f} N·m ({stall[j] / tau - 1:+.1%})",
            "current mode from rest against a constant outside torque; bisection on whether "
            "the joint advances > 1° in 1 s",
            abs(stall[j] / tau - 1.0) <= 0.05,
            "ours",
        )
    tip = stall[1] / 0.050
    res.add(
        "fingertip force",
        "≈ 25 N (design 20 N; hand-spec §1, seed 3.2.1)",
        f"{tip:.1f} N (joint 1 at 400 mA over the 50 mm distal knuckle)",
        "measured joint 1 stall torque / 50 mm",
        22.5 <= tip <= 27.5,
    )
    res.add(
        "joint 0 torque > 2 × joint 1",
        "seed 3.2.1",
        f"{stall[0] / stall[1]:.2f} × at the current limits",
        "measured stall torques",
        stall[0] > 2.0 * stall[1],
    )
    # ---- the clutch
    say("clutch: holds and slips")
    for j in (0, 1):
        holds = [drives.hold_under_torque(j, 0.97, p, seed=SEED) for p in ("step", "ramp")]
        res.add(
            f"joint {j} holds 0.97 × T_max",
            "seed 3.2.1: the clutch separates only above T_max",
            f"step: {holds[0].max_deflection_deg:.2f}° deflection; ramp (0.5 s): "
            f"{holds[1].max_deflection_deg:.2f}°; {sum(h.overload_events for h in holds)} "
            f"events, {sum(h.slips for h in holds)} slips",
            f"held at 20° in position mode, 0.97 × T_max ({drives.t_max(j):.2f} N·m) for 1 s",
            all(h.slips == 0 and h.overload_events == 0 for h in holds),
        )
        ov = [drives.overload(j, f, seed=SEED) for f in (1.03, 1.4)]
        applied = ov[1].release_after_ms + ov[1].latency_ms
        back = max(o.return_error_deg for o in ov)
        res.add(
            f"joint {j} overload at 1.03 / 1.4 × T_max",
            "one Overload per slip (issue 20); FAULT < 10 ms after 1.4 × T_max (docs/finger.md)",
            f"events {ov[0].overload_events} / {ov[1].overload_events} for "
            f"{ov[0].slips} / {ov[1].slips} slips; reported {ov[0].latency_ms:.1f} / "
            f"{ov[1].latency_ms:.1f} ms after the slip ({applied:.1f} ms after 1.4 × T_max is "
            f"applied); back within {back:.2f}°",
            "held at 20°, the torque for 0.3 s, then none for 3 s; the plant's slip count",
            all(
                o.overload_events == o.slips == o.flag_raised == o.flag_cleared == 1
                and o.latency_ms < 10.0
                and o.return_error_deg <= 0.1
                for o in ov
            )
            and applied < 10.0,
            "ours",
        )
        lo, hi = 0.97, 1.03
        for _ in range(3):
            mid = 0.5 * (lo + hi)
            if drives.overload(j, mid, seed=SEED, push_s=0.5).slips:
                hi = mid
            else:
                lo = mid
        res.add(
            f"joint {j} clutch limit T_max",
            f"eq. 3.2 T_max = F_p·r_c / sin θ = {drives.t_max(j):.2f} N·m (seed 3.2.1; values "
            "design parameters)",
            f"slips between {lo:.4f} and {hi:.4f} × T_max",
            "bisection on whether a 0.5 s outside torque slips it",
            lo <= 1.0 <= hi,
            "design",
        )
    say("grasp")
    g = drives.cylinder_grasp(700.0, 400.0, seed=SEED)
    prox = max(p for p, _ in g.module_forces_n)
    dist = max(d for _, d in g.module_forces_n)
    res.add(
        "cylinder grasp at the current limits",
        "no clutch slip in a grasp at any allowed current (issue 20)",
        f"{g.slips} slips, {g.overload_events} events; couplings carry up to "
        f"{g.peak_coupling_nm[0]:.2f} / {g.peak_coupling_nm[1]:.2f} N·m (T_max "
        f"{drives.t_max(0):.2f} / {drives.t_max(1):.2f}); knuckles read up to {prox:.1f} / "
        f"{dist:.1f} N",
        "62 mm cylinder, pre-grasp 10°/30°, then current mode 700/400 mA on all fingers for 2 s",
        g.slips == 0 and g.overload_events == 0,
    )
    n_coast, s_coast = drives.coasting_push(0.5, seed=SEED)
    n_back, s_back, _ = drives.backdriven_into_stop(0.9, 150.0, seed=SEED)
    res.add(
        "no overload without a slip",
        "issue 20: a coasting or back-driven joint 0 reached its end stop and reported Overload",
        f"coasting, 0.5 N·m: {n_coast} events; 150 mA limit, 0.9 × T_max to the stop: {n_back}",
        "joint 0 stopped (coasting) or held with a lowered current limit, pushed onto its stop",
        n_coast == s_coast == n_back == s_back == 0,
        "ours",
    )
    # ---- sensing and reporting
    say("report rate")
    rate = fig.report_rate(seed=SEED)
    res.add(
        "state report rate",
        "60 Hz (hand-spec §1, §5)",
        f"{rate:.3f} Hz",
        "state reports over 2 s (device timestamps)",
        abs(rate - 60.0) <= 0.06,
    )
    say("knuckle modules")
    for module in (0, 1):
        res.modules.extend(fig.module_map(module, MODULE_POSITIONS_MM, MODULE_FORCES_N, seed=SEED))
    inside = [r for r in res.modules if _within_film_range(r)]
    outside = [r for r in res.modules if not _within_film_range(r)]
    fe = max(abs(r.force_error) for r in inside)
    pe = max(abs(r.position_error_mm) for r in inside)
    fe_out = max(abs(r.force_error) for r in outside)
    res.add(
        "knuckle module precision",
        "force ±5 %, contact point ±1 mm over 22 mm (hand-spec §3, seed 3.2.2)",
        f"force within {fe:.1%}, point within {pe:.2f} mm where each film carries ≤ 10 N "
        f"({len(inside)} of {len(res.modules)} points); beyond that the loaded film saturates "
        f"(up to {fe_out:.0%})",
        "2–20 N at 0–22 mm on both modules (fault API contact force), reported contact",
        fe <= 0.05 and pe <= 1.0,
    )
    say("palm")
    palm = [fig.palm_rest(j, seed=SEED) for j in (0, 1)]
    res.add(
        "palm base resting error",
        "±0.1° reported, true within ±0.2° (docs/pico.md); issue 20 saw 0.118° true",
        f"reported {max(p[0] for p in palm):.2f}°, true {max(p[1] for p in palm):.3f}°",
        "40° position step of each palm base, 3 s",
        max(p[0] for p in palm) <= 0.1 and max(p[1] for p in palm) <= 0.2,
        "ours",
    )
    res.add(
        "film creep",
        "≈ 1.5 % in 10 min (hand-spec §3)",
        "not measured here (600 s of virtual time); tests/finger/test_tactile.py measures it",
        "—",
        None,
    )
    return res


def render(res: Results) -> str:
    """The markdown report."""
    lines = [
        "# Characterization of the emulated DoraHand",
        "",
        "Generated by `python -m tools.characterize` (do not edit by hand): every figure the",
        "emulator claims, measured through the host link and the fault API in virtual time",
        f"(seed {SEED}), with the claim, its source, the method and a verdict. `source`: *seed* —",
        "the design document or hand-spec; *ours* — a figure our docs state; *design* — a",
        "design parameter the measurement confirms the model implements.",
        "`tests/platform/test_characterization.py` fails when the code the figures depend on",
        "changed since this file was written.",
        "",
        f"<!-- fingerprint: {fingerprint()} -->",
        "",
        "| figure | claim (source) | measured | method | source | pass |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for f in res.figures:
        verdict = "not measured" if f.passed is None else ("pass" if f.passed else "**FAIL**")
        lines.append(
            f"| {f.name} | {f.claim} | {f.measured} | {f.method} | {f.source} | {verdict} |"
        )
    lines += [
        "",
        "## Plots",
        "",
        "![position steps](img/char_steps.png)",
        "",
        "60° position steps of joints 0 and 1 (reported angle, 60 Hz).",
        "",
        "![stall curves](img/char_stall.png)",
        "",
        "How far a current-mode joint at its current limit advances in 1 s against a constant",
        "outside torque, against that torque over its documented stall torque.",
        "",
        "![module error maps](img/char_modules.png)",
        "",
        "Knuckle module force error over contact point × force (proximal, distal); the dashed",
        "line is where the nearer film reaches its 10 N range.",
        "",
    ]
    return "\n".join(lines)
