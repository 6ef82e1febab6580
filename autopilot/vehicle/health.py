"""Input health and failsafes, judged for the vehicle (a mixin of ``Vehicle``): navigation
staleness and ESC status on the wall clock (``check_health``), ESC error counts, the ground
station's heartbeat, the depth, tilt and fence limits at every control step, and what a
failsafe does when it fires (``failsafe.py`` says what each action means). A failsafe fires
once while armed, is said, and clears when its cause goes away."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.core.model import Vec
from autopilot.vehicle.failsafe import ACTION_NAMES, DISARM, HOLD, SURFACE, FailsafeSettings
from autopilot.vehicle.modes import POSITION_MODES, Mode
from autopilot.vehicle.nav_health import NavMonitor
from autopilot.vehicle.navigator import Navigator

N_THRUSTERS = 6


@dataclass
class Health:
    nav_ok: bool = False
    escs_ok: bool = False
    last_nav_wall: float | None = None
    last_esc_wall: dict[int, float] = field(default_factory=dict)
    esc_errors: dict[int, int] = field(default_factory=dict)  # error_count last reported
    esc_faulty: set[int] = field(default_factory=set)  # error count rose
    last_gcs_wall: float | None = None  # a ground station's HEARTBEAT


class HealthChecks:
    """What ``Vehicle`` provides to these methods."""

    health: Health
    armed: bool
    mode: Mode
    fs: FailsafeSettings
    nav_timeout: float
    esc_timeout: float
    events: list[str]
    failsafes: dict[str, str]
    rejected: dict[str, int]
    zero_command: bool
    last_thrust: Vec
    _armed_wall: float | None
    navigator: Navigator | None
    nav_monitor: NavMonitor

    def disarm(self, reason: str = "") -> None:
        raise NotImplementedError

    def set_mode(self, mode: Mode | str) -> str | None:
        raise NotImplementedError

    def on_esc_status(self, esc_index: int, wall: float, error_count: int = 0) -> None:
        h = self.health
        h.last_esc_wall[esc_index] = wall
        before = h.esc_errors.get(esc_index)
        h.esc_errors[esc_index] = error_count
        if before is not None and error_count > before and esc_index not in h.esc_faulty:
            h.esc_faulty.add(esc_index)
            self.events.append(f"ESC {esc_index} reports errors ({error_count})")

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
        if self.navigator is not None:
            self.events += self.nav_monitor.aiding_events(self.navigator)
        if not self.armed:
            h.esc_faulty.clear()  # an error seen while disarmed is reported, then re-judged
            return
        fs = self.fs
        if self._armed_wall is None:
            self._armed_wall = wall
        if not nav_ok:
            self._failsafe("navigation", DISARM, f"no valid solution for {fs.nav_timeout:g} s")
        # ESCs that have not reported yet get FS_ESC_TMO from arming (the test aid
        # --arm-on-start arms at the first navigation sample, before any esc.Status)
        esc_grace = wall - self._armed_wall < fs.esc_timeout
        if (not escs_ok and not esc_grace) or h.esc_faulty:
            bad = sorted(set(range(N_THRUSTERS)) - set(fresh)) if not escs_ok \
                else sorted(h.esc_faulty)
            what = "status lost" if not escs_ok else "errors"
            self._failsafe("ESC", fs.esc_action, f"{what} for ESC {', '.join(map(str, bad))}")
        elif "ESC" in self.failsafes:
            self._clear("ESC", "all ESCs reporting")
        gcs = h.last_gcs_wall
        if gcs is not None and fs.gcs_action > 0:
            if wall - gcs > fs.gcs_timeout:
                self._failsafe("GCS", fs.gcs_action, f"no ground-station heartbeat for "
                               f"{fs.gcs_timeout:g} s")
            else:
                self._clear("GCS", "ground-station heartbeat back")
        if self.navigator is not None:
            self._judge_estimator(self.navigator)

    def _judge_estimator(self, nav: Navigator) -> None:
        """The estimator failsafe (``nav_health.NavMonitor``): FS_NAV_ACTION, except that a
        diverged attitude cannot be held or surfaced on: it disarms."""
        fs = self.fs
        mon = self.nav_monitor
        mon.threshold, mon.velocity_timeout = fs.nav_thresh, fs.nav_velocity_timeout
        got = mon.failure(nav, self.mode in POSITION_MODES)
        if got is None:
            self._clear("estimator", "estimator healthy, velocity aided or not needed")
            return
        reason, diverged = got
        action = fs.nav_action
        if diverged and action in (HOLD, SURFACE) and not nav.attitude_ok():
            action = DISARM
        self._failsafe("estimator", action, reason)

    def reject_sample(self, why: str) -> None:
        """Count a refused navigation sample; the first of each kind becomes an event."""
        self.rejected[why] = self.rejected.get(why, 0) + 1
        if self.rejected[why] == 1:
            self.events.append(f"navigation sample rejected: {why.replace('_', ' ')}")

    def _limit_crossed(self, eta: Vec) -> tuple[str, str] | None:
        fs = self.fs
        if fs.depth_max > 0 and eta[2] > fs.depth_max:
            return "depth", f"depth {eta[2]:.2f} m beyond FS_DEPTH_MAX {fs.depth_max:g} m"
        tilt = max(abs(eta[3]), abs(eta[4]))
        if fs.tilt_max > 0 and tilt > fs.tilt_max:
            return "tilt", (f"roll/pitch {math.degrees(tilt):.1f} deg beyond FS_TILT_MAX "
                            f"{math.degrees(fs.tilt_max):g} deg")
        dist = math.hypot(eta[0], eta[1])
        if fs.fence_radius > 0 and dist > fs.fence_radius:
            return "fence", (f"{dist:.1f} m from the origin, beyond FS_FENCE_R "
                             f"{fs.fence_radius:g} m")
        return None

    def _failsafe(self, name: str, action: int, reason: str) -> None:
        """Fire a failsafe once (while armed): say so and act."""
        if name in self.failsafes or not self.armed:
            return
        self.failsafes[name] = reason
        self.events.append(f"Failsafe {name}: {reason}: {ACTION_NAMES[action]}")
        if action == DISARM:
            self.last_thrust = np.zeros(N_THRUSTERS)
            self.zero_command = True
            self.disarm(f"{name} failsafe")
        elif action in (HOLD, SURFACE):
            mode = Mode.POSHOLD if action == HOLD else Mode.SURFACE
            if self.mode != mode or action == HOLD:  # (POSHOLD again: can it still hold?)
                why = self.set_mode(mode)
                if why is not None and action == HOLD and self.set_mode(Mode.ALT_HOLD) is None:
                    # no position to hold (no velocity aiding): hold depth and heading
                    self.events.append(f"Failsafe {name}: POSHOLD impossible ({why}): "
                                       "holding depth in ALT_HOLD")
                elif why is not None:  # cannot hold without navigation: disarm instead
                    self.zero_command = True
                    self.disarm(f"{name} failsafe ({mode.name} impossible: {why})")

    def _clear(self, name: str, how: str) -> None:
        if self.failsafes.pop(name, None) is not None:
            self.events.append(f"Failsafe {name} cleared: {how}")

    def on_gcs_heartbeat(self, wall: float) -> None:
        self.health.last_gcs_wall = wall

    def take_zero_command(self) -> bool:
        """True once after a failsafe cut the thrust: send a zero command now."""
        z, self.zero_command = self.zero_command, False
        return z
