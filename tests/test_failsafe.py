"""Failsafes, judged by the vehicle in process (plant and clock driven by the test): each fires
once with a STATUSTEXT-worthy event, takes its action, and clears."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.vehicle.modes import Mode
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.vehicle import Vehicle
from sitl.plant_runner import PlantRunner


class Rig:
    """Vehicle + plant, currents off; wall clock = simulation time (speed-up 1)."""

    def __init__(self, controller: str = "antsmc", **params: float) -> None:
        self.p = ParamSet({"CUR_MODEL": 0, **params})
        self.v = Vehicle(self.p, controller)
        self.plant = PlantRunner(self.p)
        self.events: list[str] = []
        self.escs(0.0)

    def escs(self, wall: float, errors: int = 0, skip: int | None = None) -> None:
        for i in range(6):
            if i != skip:
                self.v.on_esc_status(i, wall, errors if i == 0 else 0)

    def step(self, nav: bool = True, escs: bool = True, gcs: bool = True,
             eta: np.ndarray | None = None) -> None:
        t = self.plant.t
        if nav:
            sample = NavSample(t, self.plant.eta.copy() if eta is None else eta,
                               self.plant.nu.copy())
            thrust = self.v.on_nav(sample, t)
            assert thrust is not None
        else:
            thrust = np.zeros(6)
        if escs:
            self.escs(t)
        if gcs:
            self.v.on_gcs_heartbeat(t)
        if round(t / 0.01) % 10 == 0:
            self.v.check_health(t)
        self.events += self.v.take_events()
        self.plant.step(thrust)

    def run(self, seconds: float, **kw: object) -> None:
        for _ in range(int(round(seconds / 0.01))):
            self.step(**kw)  # type: ignore[arg-type]

    def armed_in(self, mode: Mode) -> None:
        self.run(0.2)
        assert self.v.set_mode(mode) is None and self.v.arm() is None, self.v.arm_refusal()

    def fired(self, name: str) -> str:
        hits = [e for e in self.events if e.startswith(f"Failsafe {name}:")]
        assert len(hits) == 1, self.events  # once, not every step
        return hits[0]


def test_navigation_lost_disarms_with_zero_thrust() -> None:
    r = Rig()
    r.armed_in(Mode.POSHOLD)
    r.run(1.0)
    r.run(0.7, nav=False)  # FS_NAV_TMO 0.5 s
    assert "no valid solution for 0.5 s: disarming" in r.fired("navigation")
    assert not r.v.armed and r.v.take_zero_command() and not r.v.take_zero_command()
    assert "failsafe active" not in (r.v.arm_refusal() or "")  # disarming clears it
    assert r.v.arm_refusal() == "navigation not healthy"


@pytest.mark.parametrize(("action", "mode", "armed"), [
    (1, Mode.POSHOLD, True), (2, Mode.POSHOLD, False), (3, Mode.POSHOLD, True),
    (4, Mode.SURFACE, True)])
def test_gcs_heartbeat_lost_takes_the_configured_action(action: int, mode: Mode,
                                                        armed: bool) -> None:
    r = Rig(FS_GCS_ENABLE=action, FS_GCS_TIMEOUT=2.0)
    r.armed_in(Mode.GUIDED if action == 3 else Mode.POSHOLD)
    r.run(1.0)
    r.run(1.9, gcs=False)
    assert not any(e.startswith("Failsafe GCS") for e in r.events)  # 1.9 s < 2 s
    r.run(0.3, gcs=False)
    assert "no ground-station heartbeat for 2 s" in r.fired("GCS")
    assert r.v.armed == armed and (not armed or r.v.mode == mode)
    if armed:
        r.run(0.2)  # the heartbeat is back
        assert "Failsafe GCS cleared: ground-station heartbeat back" in r.events
        assert r.v.mode == mode  # as ArduSub: the failsafe's mode stays


def test_gcs_failsafe_needs_a_gcs_first_and_can_be_disabled() -> None:
    r = Rig(FS_GCS_TIMEOUT=1.0)
    r.run(0.2, gcs=False)
    assert r.v.set_mode(Mode.POSHOLD) is None and r.v.arm() is None
    r.run(3.0, gcs=False)  # never heard a ground station (scripted, --arm-on-start use)
    assert r.v.armed and not r.v.failsafes
    r = Rig(FS_GCS_ENABLE=0, FS_GCS_TIMEOUT=1.0)
    r.armed_in(Mode.POSHOLD)
    r.run(3.0, gcs=False)
    assert r.v.armed and not r.v.failsafes


def test_esc_lost_or_reporting_errors() -> None:
    r = Rig(FS_ESC_ACTION=4)
    r.armed_in(Mode.POSHOLD)
    r.run(0.5)
    for _ in range(150):  # ESC 3 silent for 1.5 s > FS_ESC_TMO 1 s
        r.step(escs=False)
        r.escs(r.plant.t, skip=3)
    assert "status lost for ESC 3: surfacing" in r.fired("ESC")
    assert r.v.mode == Mode.SURFACE
    r = Rig()
    r.armed_in(Mode.POSHOLD)
    r.escs(r.plant.t, errors=5)  # ESC 0's error count rises
    r.run(0.2)
    assert "errors for ESC 0: disarming" in r.fired("ESC") and not r.v.armed
    assert r.v.arm_refusal() is None  # re-judged once disarmed; counts must rise again


def test_limits_depth_tilt_fence() -> None:
    r = Rig(FS_DEPTH_MAX=0.5)
    r.armed_in(Mode.GUIDED)
    r.v.guided_position(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    r.run(20.0)
    assert "depth 0.50 m beyond FS_DEPTH_MAX 0.5 m: surfacing" in r.fired("depth")
    assert r.v.mode == Mode.SURFACE and r.plant.eta[2] < 0.5
    r.run(1.0)
    assert "Failsafe depth cleared: back within the limit" in r.events
    for name, kw, eta in (("tilt", {"FS_TILT_MAX": 30.0}, [0, 0, 0.2, 0.6, 0, 0]),
                          ("fence", {"FS_FENCE_R": 10.0}, [8.0, 6.5, 0.2, 0, 0, 0])):
        r = Rig(FS_LIM_ACTION=2, **kw)
        r.armed_in(Mode.POSHOLD)
        r.step(eta=np.array(eta, dtype=float))  # a navigation sample beyond the limit
        assert r.fired(name).endswith(": disarming") and not r.v.armed
        assert r.v.arm_refusal().startswith(f"{name} limit: ")  # type: ignore[union-attr]


def test_controller_sanity_never_lets_a_wild_command_out() -> None:
    # K1_psi starts at ASMC_K10_PSI = 7 and rises at 1.7/s while |s_psi| > mu = 0.001: with a
    # 0.3 rad heading step it passes 7.05 within a fraction of a second
    r = Rig(FS_K1_MAX=7.05)
    r.armed_in(Mode.GUIDED)
    r.v.guided_position(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.3]))
    r.run(2.0)
    assert "beyond FS_K1_MAX 7.05: disarming" in r.fired("controller")
    assert not r.v.armed and np.all(r.v.last_thrust == 0)
    # a non-finite pose never gets this far (nav_input refuses it); a non-finite command does
    r = Rig()
    r.armed_in(Mode.POSHOLD)
    r.run(0.02)  # the controller starts (fresh state) at the first step after arming
    r.v.loop.ctrl.K1 = np.full(6, math.nan)
    r.run(0.05)
    assert "non-finite command" in r.fired("controller") and not r.v.armed


def test_pid_is_not_taken_for_a_wild_adaptive_gain() -> None:
    # PID has no adaptive gain and logs K1 as NaN: the K1 check (a NaN fails it) must not
    # disarm it. It used to, at the first step. A 0.3 m north step in GUIDED goes through the
    # reference model, whose x reaches 0.298 m after 15 s (measured; the ANTSMC follows the
    # same curve to the millimetre): PID still armed, no failsafe, within 2 mm of the reference.
    r = Rig("pid")
    r.armed_in(Mode.GUIDED)
    r.v.guided_position(np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    r.run(15.0)
    assert r.v.armed and not r.v.failsafes, r.events
    assert r.v.last_ref is not None
    assert r.v.last_ref.eta[0] == pytest.approx(0.298, abs=0.001)
    assert r.plant.eta[0] == pytest.approx(r.v.last_ref.eta[0], abs=0.002)


def test_arming_checks_parameters_and_failsafes() -> None:
    r = Rig(ASMC_K10_Y=0.001)  # below ASMC_KMIN_Y 0.01
    r.run(0.2)
    assert r.v.arm() == "parameters inconsistent: ASMC_K10_Y 0.001 is below ASMC_KMIN_Y 0.01"
