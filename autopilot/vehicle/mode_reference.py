"""The reference each closed-loop mode gives the controller (``Vehicle``'s module docstring
says what each mode flies).

One call per control step, ``_mode_reference``: the reference, the axes the pilot drives with
a force instead (STABILIZE, ALT_HOLD, ACRO) and whether thrust is off (SURFACE once surfaced,
AUTO after NAV_LAND). The hold target ``_target`` and the reference model are the state they
share: POSHOLD's sticks move the target, GUIDED's setpoints replace it (``guided_commands.py``),
a pause brakes to it.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core.angles import wrap
from autopilot.core.model import Vec
from autopilot.core.reference import Reference, ReferenceFn
from autopilot.core.reference_model import ReferenceModel
from autopilot.vehicle.guided import Setpoint
from autopilot.vehicle.mission_runner import MissionRunner
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.pilot import PilotInput, PilotSettings, acro_rates, velocity_command

ACRO_PITCH_MAX = math.radians(80.0)  # the Euler-angle reference is singular at 90 deg
PILOT_FORCE_MODES = (Mode.STABILIZE, Mode.ALT_HOLD, Mode.ACRO)  # the pilot drives translation


class ModeReferences:
    """What ``Vehicle`` provides to these methods."""

    mode: Mode
    paused: bool
    mission: MissionRunner
    refmodel: ReferenceModel
    setpoint: Setpoint | None
    events: list[str]
    pilot_settings: PilotSettings
    acro_accel: float
    man_yaw_rate: float
    surf_depth: float
    guided_timeout: float
    _target: Vec
    _stick_moving: np.ndarray
    _acro_w: Vec
    _surfaced: bool
    _traj: ReferenceFn | None
    _traj_t0: float

    def _mode_reference(self, t: float, eta: Vec, eta_dot: Vec | None, pilot: PilotInput,
                        dt: float, sticks: tuple[float, float, float, float], gain: Vec
                        ) -> tuple[Reference, dict[int, float], bool]:
        """This step's reference; the axes left to the pilot, with the force on each; and
        whether thrust is off. ``sticks`` are the pilot's (x, y, z, yaw) after the deadband
        and expo (``pilot.forces``), ``gain`` the force per unit stick; ``eta_dot`` (eq. (1))
        is given in the pilot's modes."""
        override: dict[int, float] = {}
        if self.mode in PILOT_FORCE_MODES:
            if self.mode == Mode.ACRO:
                ref = self._acro_step(pilot, dt)
            elif self.mode == Mode.ALT_HOLD:
                self._target[5] += dt * sticks[3] * self.man_yaw_rate
                ref = self._stick_step(pilot, eta, dt, horizontal=False)
            else:
                self._target[5] += dt * sticks[3] * self.man_yaw_rate
                ref = self.refmodel.step(self._target, dt)
            free = (0, 1) if self.mode == Mode.ALT_HOLD else (0, 1, 2)
            x, v = ref.eta.copy(), ref.eta_dot.copy()
            assert eta_dot is not None
            for i in free:  # translation left to the pilot: no error on these axes
                x[i], v[i] = eta[i], eta_dot[i]
                self.refmodel.set_axis(i, float(eta[i]))
                override[i] = sticks[i] * gain[i]
            ref = Reference(x, v, np.where(np.isin(np.arange(6), free), 0.0, ref.eta_ddot))
        elif self.mode == Mode.SURFACE:
            self._target[2] = 0.0
            ref = self.refmodel.step(self._target, dt)
            if eta[2] <= self.surf_depth and not self._surfaced:
                self._surfaced = True
                self.events.append("surfaced: thrust off")
            if self._surfaced:
                return ref, override, True
        elif self.paused:  # AUTO or GUIDED, DO_PAUSE_CONTINUE: brake, then hold
            ref = self._stick_step(PilotInput(), eta, dt, horizontal=True)
        elif self.mode == Mode.GUIDED:
            ref = self._guided_reference(t, dt)
        elif self.mode == Mode.AUTO:
            ref = self.mission.step(t, eta)
            if self.mission.thrust_off:  # NAV_LAND done: floating at the surface
                return ref, override, True
        else:  # POSHOLD
            ref = self._stick_step(pilot, eta, dt, horizontal=True)
        return ref, override, False

    def _acro_step(self, pilot: PilotInput, dt: float) -> Reference:
        """ACRO's attitude reference: the body-rate reference slews to the sticks' rates within
        REF_DWMAX (so the controller never sees a rate step), and the attitude target moves at
        the Euler rates it gives, eta_2_dot = T(eta_2) omega (eq. (3)). Translation is the
        pilot's (the caller frees x, y, z)."""
        cmd = np.array(acro_rates(pilot, self.pilot_settings))
        step = np.clip(cmd - self._acro_w, -self.acro_accel * dt, self.acro_accel * dt)
        self._acro_w = self._acro_w + step
        tr = dyn.trig(self._target)  # of the attitude target
        att_dot = np.array(dyn.euler_rates(tr, *self._acro_w))
        att = self._target[3:6] + dt * att_dot
        att[1] = min(max(att[1], -ACRO_PITCH_MAX), ACRO_PITCH_MAX)
        att[0], att[2] = wrap(att[0]), wrap(att[2])
        self._target[3:6] = att
        x, v, a = self._target.copy(), np.zeros(6), np.zeros(6)
        v[3:] = att_dot
        if dt > 0:
            a[3:] = dyn.euler_rates(tr, *(step / dt))
        return Reference(x, v, a)

    def _stick_step(self, pilot: PilotInput, eta: Vec, dt: float, horizontal: bool
                    ) -> Reference:
        """Reference-model step toward the held pose, at the sticks' velocities on the axes
        they move. An axis whose stick returns to neutral brakes (velocity 0, within the
        acceleration limit) and is held where it stops, so it does not overshoot and come
        back; rising stops at the surface."""
        v = velocity_command(pilot, float(eta[5]), self.pilot_settings, horizontal)
        asked = np.isfinite(v)
        rm = self.refmodel
        braking = self._stick_moving & ~asked & (np.abs(rm.v) > 1e-3)
        v[braking] = 0.0
        if asked[2] and v[2] < 0.0:  # rising: slow down in time to stop at the surface
            depth = float(rm.x[2])
            v[2] = max(v[2], -math.sqrt(2.0 * rm.gains.a_max[2] * depth)) if depth > 0.0 \
                else np.nan
        self._stick_moving = np.isfinite(v)
        ref = rm.step(self._target, dt, v if self._stick_moving.any() else None)
        self._target = np.where(self._stick_moving, ref.eta, self._target)
        self._target[2] = max(self._target[2], 0.0)  # never above the surface
        return ref

    def _heading_free(self) -> bool:
        """Nobody set the heading: an AUTO leg without a yaw of its own, or a GUIDED setpoint
        (position or velocity) that gives neither yaw nor yaw rate. GUID_CUR_HDG acts there."""
        if self.paused:
            return False
        if self.mode == Mode.AUTO:
            return self.mission.heading_free
        sp = self.setpoint
        return (self.mode == Mode.GUIDED and self._traj is None and sp is not None
                and not math.isfinite(sp.pos[5]) and not math.isfinite(sp.vel[5]))

    def _guided_reference(self, t: float, dt: float) -> Reference:
        if self._traj is not None:
            return self._traj(t - self._traj_t0)
        sp = self.setpoint
        if sp is not None and sp.stream and t - sp.t > self.guided_timeout:
            self.events.append(f"GUIDED: setpoint stream lost for {self.guided_timeout:g} s: "
                               "holding the pose")
            # stop (velocity 0 through the reference model) and hold where the stop ends
            nan3 = np.full(3, np.nan)
            stop = np.concatenate([np.zeros(3), nan3])
            self.setpoint = sp = Setpoint(np.concatenate([nan3, self._target[3:]]), stop,
                                          np.full(6, np.nan), t, stream=False)
        if sp is None:
            return self.refmodel.step(self._target, dt)
        if sp.direct:
            tau = t - sp.t
            acc = np.nan_to_num(sp.acc)
            vel = np.where(np.isfinite(sp.vel), sp.vel, 0.0)
            pos = np.where(np.isfinite(sp.pos), sp.pos, self.refmodel.x)
            x = pos + vel * tau + 0.5 * acc * tau * tau
            v = vel + acc * tau
            # attitude axes not given: keep the reference model's values (level, held yaw)
            rm = self.refmodel.step(np.where(np.isfinite(sp.pos), sp.pos, self._target), dt)
            given = np.isfinite(sp.pos) & np.isfinite(sp.vel)
            ref = Reference(np.where(given, x, rm.eta), np.where(given, v, rm.eta_dot),
                            np.where(given, acc, rm.eta_ddot))
            self.refmodel.follow(ref)
            return ref
        target = np.where(np.isfinite(sp.pos), sp.pos, self._target)
        if np.isfinite(sp.pos).any():
            self._target = target
        if not sp.near:  # a far target: its velocity is where it ends, not how to get there
            return self.refmodel.step(target, dt)
        v_target = np.where(np.isfinite(sp.vel), sp.vel, np.nan)
        if np.isfinite(v_target).any():
            ref = self.refmodel.step(target, dt, v_target)
            moving = np.isfinite(v_target)
            self._target = np.where(moving, ref.eta, self._target)
            return ref
        return self.refmodel.step(target, dt)
