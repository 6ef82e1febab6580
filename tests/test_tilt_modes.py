"""The tilt authority on the vehicle (issue 18): it acts where a position is flown and nobody
gives the attitude (POSHOLD, AUTO, GUIDED position targets), and a tilt in progress goes back
to the attitude reference through its rate- and acceleration-limited filter when the vehicle
leaves those modes (here for ALT_HOLD, where the pilot flies). ATT_TILT_ENABLE 0 (a camera
payload) keeps the vehicle level. The vehicle and its plant in process, the paper's currents,
seed 6 (one whose current overpowers level flight, docs/tilt-authority.md)."""

from __future__ import annotations

import numpy as np

from autopilot.links.parm_file import load_parm_files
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
