"""The autopilot's vehicle state: arming, the control loop, and health of its inputs.

Event-driven (DESIGN.md section 3): ``on_nav`` runs one control step per navigation sample and
returns the thrusts to command; disarmed means zero thrust. Health (navigation stale, ESC status
lost) is judged on the wall clock by ``check_health``; what to do about it belongs to the
failsafe layer, here it is reported as events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.core.model import Vec
from autopilot.vehicle.control_loop import ControlLoop, ControlOutput
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet

N_THRUSTERS = 6


@dataclass
class Health:
    nav_ok: bool = False
    escs_ok: bool = False
    last_nav_wall: float | None = None
    last_esc_wall: dict[int, float] = field(default_factory=dict)


class Vehicle:
    def __init__(self, params: ParamSet, controller: str = "antsmc",
                 trajectory_name: str = "paper-helix") -> None:
        self.params = params
        self.loop = ControlLoop(params, controller, trajectory_name)
        self.armed = False
        self.arm_on_next_sample = False
        self.health = Health()
        self.nav_timeout = params["FS_NAV_TMO"]
        self.esc_timeout = params["FS_ESC_TMO"]
        self.last_sample: NavSample | None = None
        self.last_output: ControlOutput | None = None
        self.last_thrust: Vec = np.zeros(N_THRUSTERS)
        self.samples = 0
        self.rejected: dict[str, int] = {}
        self.events: list[str] = []

    def arm(self) -> None:
        """Arm; tracking starts (t0, eta0) at the next navigation sample."""
        if not self.armed:
            self.armed = True
            self.arm_on_next_sample = True
            self.events.append("armed")

    def disarm(self) -> None:
        if self.armed:
            self.armed = False
            self.events.append("disarmed")

    def on_nav(self, sample: NavSample, wall: float) -> Vec | None:
        """Thrusts (N) answering this sample, or None when the sample is refused."""
        last = self.last_sample
        if last is not None and sample.t < last.t:
            self._reject("out_of_order")
            return None
        self.health.last_nav_wall = wall
        if last is not None and sample.t == last.t:
            return self.last_thrust  # the same sample again (lockstep start): same answer
        self.last_sample = sample
        self.samples += 1
        if not self.armed:
            self.last_output = None
            self.last_thrust = np.zeros(N_THRUSTERS)
            return self.last_thrust
        if self.arm_on_next_sample:
            self.loop.start(sample.t, sample.eta)
            self.arm_on_next_sample = False
        out = self.loop.step(sample.t, sample.eta, sample.nu)
        if not out.finite:
            self.events.append(f"controller output non-finite at t = {sample.t:.3f} s: "
                               "thrust zero")
        self.last_output = out
        self.last_thrust = out.thrust
        return out.thrust

    def on_esc_status(self, esc_index: int, wall: float) -> None:
        self.health.last_esc_wall[esc_index] = wall

    def check_health(self, wall: float) -> None:
        h = self.health
        nav_ok = h.last_nav_wall is not None and wall - h.last_nav_wall <= self.nav_timeout
        if nav_ok != h.nav_ok:
            self.events.append("navigation healthy" if nav_ok else
                               f"navigation stale: no solution for {self.nav_timeout:g} s")
            h.nav_ok = nav_ok
        fresh = [i for i, w in h.last_esc_wall.items() if wall - w <= self.esc_timeout]
        escs_ok = len(fresh) == N_THRUSTERS
        if escs_ok != h.escs_ok:
            missing = sorted(set(range(N_THRUSTERS)) - set(fresh))
            self.events.append("ESC status healthy" if escs_ok else
                               f"ESC status lost for ESC {', '.join(map(str, missing))}")
            h.escs_ok = escs_ok

    def _reject(self, why: str) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + 1
        if self.rejected[why] == 1:
            self.events.append(f"navigation sample rejected: {why.replace('_', ' ')}")

    def take_events(self) -> list[str]:
        ev, self.events = self.events, []
        return ev
