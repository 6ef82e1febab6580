"""One control step: reference -> controller -> mixer. Shared by uuv-sim and uuv-autopilot.

The loop is event-driven: ``step(t, eta, nu)`` is called once per navigation sample, and the
interval to the previous sample is what the controller's internal states integrate over.
The reference trajectory starts at ``start(t0, eta0)`` (arming): its time is t - t0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.antsmc import Antsmc
from autopilot.core.current_heading import CurrentHeading
from autopilot.core.disturbance_observer import DisturbanceObserver
from autopilot.core.model import Vec, VehicleModel, rotation_matrix
from autopilot.core.pid import ComputedTorquePid
from autopilot.core.reference import Reference, ReferenceFn, trajectory
from autopilot.core.scalar import ScalarMixer
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet

CONTROLLERS = ("antsmc", "pid")


@dataclass(frozen=True, slots=True)
class ControlOutput:
    thrust: Vec  # N, after saturation: what is commanded to the thrusters
    saturated: NDArray[np.bool_]  # per thruster
    tau: Vec  # controller's desired generalised force
    ref: Reference
    K1: Vec  # NaN for controllers without adaptive gains
    s: Vec  # NaN for controllers without a sliding surface
    finite: bool  # False: the controller produced a non-finite tau; thrust is zero


def make_controller(name: str, model: VehicleModel, params: ParamSet, fast: bool = True
                    ) -> Antsmc | ComputedTorquePid:
    if name == "antsmc":
        return Antsmc(model, config.antsmc_gains(params), fast)
    if name == "pid":
        return ComputedTorquePid(model, config.pid_gains(params))
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")


class ControlLoop:
    def __init__(self, params: ParamSet, controller: str = "antsmc",
                 trajectory_name: str = "paper-helix", fast: bool = True) -> None:
        """``fast``: scalar paths for ANTSMC and mixer (``autopilot.core.scalar``); False runs
        the readable numpy references."""
        self.model = config.vehicle_model(params)
        self.geom: ThrusterGeometry = config.thruster_geometry(params)
        self.controller_name = controller
        self.trajectory_name = trajectory_name
        self._params = params
        self.fast = fast
        self._allocate = config.allocator(params)
        self._mixer = ScalarMixer(self.geom) if fast and params["THR_ALLOC"] == 0 else None
        self.ctrl = make_controller(controller, self.model, params, fast)
        self.dob = self._observer(params)
        self.heading: CurrentHeading | None = None  # current-aware heading, from the first step
        self.t0 = 0.0
        self._ref: ReferenceFn | None = None
        self._t_last: float | None = None
        self._saturated = False

    def _observer(self, params: ParamSet) -> DisturbanceObserver | None:
        w = params["ASMC_DOB_W"]
        return DisturbanceObserver(self.model, w) if w > 0 else None

    @property
    def started(self) -> bool:
        return self._ref is not None

    def mix(self, tau: Vec) -> tuple[Vec, NDArray[np.bool_]]:
        """The mixer alone (MANUAL: pilot forces straight to the thrusters)."""
        mixed = self._allocate(self.geom, tau)
        return mixed.thrust, mixed.saturated

    def start(self, t0: float, eta0: Vec) -> None:
        """Begin tracking at time t0 from pose eta0 (fresh controller state)."""
        self.ctrl = make_controller(self.controller_name, self.model, self._params, self.fast)
        self.dob = self._observer(self._params)
        self.heading = None
        self.t0 = t0
        self._ref = trajectory(self.trajectory_name, np.array(eta0, dtype=float))
        self._t_last = None
        self._saturated = False

    def set_params(self, params: ParamSet) -> None:
        """New parameters take effect at the next step; controller states (K1, integral) stay."""
        self._params = params
        self.model = config.vehicle_model(params)
        self.geom = config.thruster_geometry(params)
        self._allocate = config.allocator(params)
        self._mixer = ScalarMixer(self.geom) if self.fast and params["THR_ALLOC"] == 0 else None
        w = params["ASMC_DOB_W"]
        if w <= 0:
            self.dob = None
        elif self.dob is None:
            self.dob = self._observer(params)
        else:
            self.dob.model, self.dob.lam = self.model, w
        if self.heading is not None:
            self.heading.gains = config.current_heading_gains(params)
        if isinstance(self.ctrl, Antsmc):
            self.ctrl.set_model(self.model, config.antsmc_gains(params))
        else:
            self.ctrl.set_model(self.model, config.pid_gains(params))

    @property
    def adaptive(self) -> bool:
        """Whether the controller has an adaptive gain K1 (the ANTSMC; PID logs K1 as NaN)."""
        return isinstance(self.ctrl, Antsmc)

    def step(self, t: float, eta: Vec, nu: Vec) -> ControlOutput:
        """One step on the trajectory given at construction (time since ``start``)."""
        if self._ref is None:
            self.start(t, eta)
        assert self._ref is not None
        # GUID_CUR_HDG frees the scenario's heading (uuv-sim, the saturation study)
        return self.step_ref(t, eta, nu, self._ref(t - self.t0),
                             heading_free=self._params["GUID_CUR_HDG"] == 1)

    def step_ref(self, t: float, eta: Vec, nu: Vec, ref: Reference,
                 tau_override: dict[int, float] | None = None,
                 heading_free: bool = False) -> ControlOutput:
        """One step toward ``ref``; ``tau_override`` replaces body-frame tau components (pilot
        inputs in STABILIZE / ALT_HOLD) before the mixer. ``heading_free``: the caller gives no
        heading; with GUID_CUR_HDG the loop steers ref's heading into the current."""
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        d_hat = None if self.dob is None else self.dob.estimate(nu, dt)
        if d_hat is not None and heading_free and self._params["GUID_CUR_HDG"] == 1:
            ref = self._into_current(eta, ref, d_hat, dt)
        else:
            self.heading = None
        tau = self.ctrl.update(eta, nu, ref, dt, self._saturated)
        if d_hat is not None:  # the estimated current force, fed forward
            tau = tau - d_hat
        tau_l = tau.tolist()  # Python floats: cheaper than numpy for six numbers, every step
        finite = all(map(math.isfinite, tau_l))
        if not finite:
            tau, tau_l = np.zeros(6), [0.0] * 6
        if tau_override:
            tau = tau.copy()
            for axis, value in tau_override.items():
                tau[axis] = value
            tau_l = tau.tolist()
        if self._mixer is not None:
            T, sat = self._mixer.mix(tau_l)
            thrust, saturated = np.array(T), np.array(sat)
            self._saturated = any(sat)
        else:
            mixed = self._allocate(self.geom, tau)
            thrust, saturated = mixed.thrust, mixed.saturated
            self._saturated = bool(saturated.any())
        if self._saturated and isinstance(self.ctrl, Antsmc) and self.ctrl.gains.saturation_aware:
            # per axis: what of tau the thrusters could not deliver
            unmet = np.abs(self.geom.B @ thrust - tau) > 1e-9 * (1.0 + np.abs(tau))
            self.ctrl.actuated(unmet)
        if self.dob is not None:
            self.dob.applied(eta, nu, self.geom.B @ thrust)
        return ControlOutput(thrust, saturated, tau, ref, self.ctrl.K1_k, self.ctrl.s, finite)

    def _into_current(self, eta: Vec, ref: Reference, d_hat: Vec, dt: float) -> Reference:
        """ref with its heading (and rate, acceleration) from the current-aware heading."""
        if self.heading is None:  # starts from the reference's heading: no jump
            self.heading = CurrentHeading(config.current_heading_gains(self._params),
                                          float(ref.eta[5]))
            dt = 0.0
        f = rotation_matrix(eta[3], eta[4], eta[5]) @ d_hat[:3]
        psi, r, r_dot = self.heading.step(float(f[0]), float(f[1]), dt)
        e, ed, edd = ref.eta.copy(), ref.eta_dot.copy(), ref.eta_ddot.copy()
        e[5], ed[5], edd[5] = psi, r, r_dot
        return Reference(e, ed, edd)
