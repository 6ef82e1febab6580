"""The tilt authority on the vehicle (issue 18): it acts where a position is flown and nobody
gives the attitude (POSHOLD, AUTO, GUIDED position targets), and a tilt in progress goes back
to the attitude reference through its rate- and acceleration-limited filter when the vehicle
leaves those modes (here for ALT_HOLD, where the pilot flies). ATT_TILT_ENABLE 0 (a camera
payload) keeps the vehicle level. The vehicle and its plant in process, the paper's currents,
seed 6 (one whose current overpowers level flight, docs/tilt-authority.md). In AUTO the
mission allows or forbids the tilt per leg (its USER_1 tilt permits)."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import mission as mi
from autopilot.core.mission import MissionItem
from autopilot.links.parm_file import load_parm_files
from autopilot.vehicle import mission_runner
from autopilot.vehicle.modes import Mode
from tests.test_failsafe import Rig

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def tilt_rig(**extra: float) -> Rig:
    p = load_parm_files([ROOT / "params" / "tilt-authority.parm"])
    base = Rig().p
    over = {n: v for n, v in p.items() if v != base[n] and n != "CUR_MODEL"}
    return Rig(**{**over, "CUR_MODEL": 2, "SIM_SEED": 6, **extra})


def fly(r: Rig, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(reference roll/pitch, plant roll/pitch) per step, degrees."""
    ref, plant = [], []
    for _ in range(int(round(seconds / 0.01))):
        r.step()
        assert r.v.last_ref is not None
        ref.append(r.v.last_ref.eta[3:5].copy())
        plant.append(r.plant.eta[3:5].copy())
    return np.degrees(np.array(ref)), np.degrees(np.array(plant))


def test_poshold_tilts_and_alt_hold_takes_it_back_smoothly() -> None:
    r = tilt_rig()
    r.armed_in(Mode.POSHOLD)
    ref, plant = fly(r, 40.0)
    assert np.abs(ref).max() > 5.0, np.abs(ref).max()  # measured about 20 deg
    assert np.abs(plant).max() <= r.p["ATT_TILT_MAX"] + 5.0, np.abs(plant).max()
    assert r.v.set_mode(Mode.ALT_HOLD) is None
    back, _ = fly(r, 15.0)
    # the new mode's reference starts at the attitude flown, as every mode change's does
    # (within the tracking error of the tilt: measured 0.7 deg from the last reference);
    # from there continuous, at most the tilt filter's ATT_TILT_RATE (20 deg/s) per 0.01 s
    # step (measured 0.05 deg), and level again (within 0.1 deg) after 15 s
    assert np.abs(back[0] - plant[-1]).max() < 0.1, (back[0], plant[-1])
    assert np.abs(np.diff(back, axis=0)).max() <= 0.2
    assert np.abs(back[-1]).max() < 0.1, back[-1]


def test_enable_0_keeps_the_reference_level() -> None:
    r = tilt_rig(ATT_TILT_ENABLE=0)
    r.armed_in(Mode.POSHOLD)
    ref, _ = fly(r, 40.0)
    # the reference starts at the attitude the current gave the vehicle before arming and
    # the reference model takes it level; from then on level (the tilted run: ~20 deg)
    assert np.abs(ref[1000:]).max() < 0.05, np.abs(ref[1000:]).max()  # measured 0.027 deg
    assert np.abs(ref[-1]).max() < 1e-6, ref[-1]


def _hold(seq: int, seconds: float) -> MissionItem:
    """Station keeping 1 m deep above the start for ``seconds`` (radius 5 m: the current may
    push the vehicle off the point, the hold counts from the arrival)."""
    return MissionItem(seq, mi.FRAME_LOCAL_NED, mi.NAV_WAYPOINT, 0, 1, seconds, 5.0, 0.0,
                       math.nan, 0, 0, 1.0)


def _permit(seq: int, allowed: float) -> MissionItem:
    return MissionItem(seq, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, allowed, 0.0, 0.0, 0.0, 0,
                       0, 0.0)


# a tilted leg, a level leg, a tilted leg: the permit takes effect from its item on. On seed 6
# the current overpowers level flight from about 15 s to 65 s (an all-allowed hold tilts up to
# 20 deg there), so each leg meets it
PERMITS = [_hold(0, 18.0), _permit(1, 0.0), _hold(2, 15.0), _permit(3, 1.0), _hold(4, 20.0)]


def fly_mission(r: Rig, items: list[MissionItem]) -> dict[int, np.ndarray]:
    """AUTO through ``items``: the reference's roll and pitch (degrees) per step, by the item
    being flown."""
    for it in items:
        mi.check_item(it)
    mi.check_mission(items)
    r.v.load_mission(items)
    r.armed_in(Mode.AUTO)
    by_item: dict[int, list[np.ndarray]] = {}
    while r.v.mission.state != mission_runner.COMPLETE:
        r.step()
        assert r.v.last_ref is not None
        by_item.setdefault(r.v.mission.current, []).append(r.v.last_ref.eta[3:5].copy())
        assert r.plant.t < 200.0, "the mission did not complete"
    return {k: np.degrees(np.array(v)) for k, v in by_item.items()}


def test_mission_tilt_permit_per_leg() -> None:
    legs = fly_mission(tilt_rig(), PERMITS)
    assert set(legs) == {0, 2, 4}  # the permits are done at once, without a control step
    first, level, again = (np.abs(legs[k]).max(axis=1) for k in (0, 2, 4))
    assert first.max() > 5.0, first.max()  # the allowed leg tilts (measured 20.3 deg)
    # forbidden: the tilt in progress (3.3 deg when the leg starts) goes back through the
    # filter (ATT_TILT_RATE 20 deg/s: at most 0.2 deg per step, measured 0.05), then the
    # reference is level for the rest of the leg (after 5 s: measured 1e-4 deg)
    assert np.abs(np.diff(legs[2], axis=0)).max() <= 0.2
    assert level[500:].max() < 0.1, level[500:].max()
    assert again.max() > 5.0, again.max()  # allowed again from the second permit (19.3 deg)


def test_enable_0_wins_over_a_mission_permit() -> None:
    legs = fly_mission(tilt_rig(ATT_TILT_ENABLE=0), PERMITS)
    for k in (0, 2, 4):  # level throughout (measured 0.0 deg; tilted: up to 20 deg)
        assert np.abs(legs[k]).max() < 0.05, k
