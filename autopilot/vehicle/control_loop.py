"""One control step: reference -> controller -> mixer. Shared by uuv-sim and uuv-autopilot.

The loop is event-driven: ``step(t, eta, nu)`` is called once per navigation sample, and the
interval to the previous sample is what the controller's internal states integrate over.
The reference trajectory starts at ``start(t0, eta0)`` (arming): its time is t - t0.

The step itself is ``autopilot.core.control.control_step``, the compiled function the
in-process runs and campaigns call too (``sitl/kernel.py``); this class holds its
configuration and state arrays, and turns its outputs into a ``ControlOutput``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core import control
from autopilot.core import dynamics as dyn
from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.angles import wrap
from autopilot.core.antsmc import gains_matrix
from autopilot.core.current_heading import PSI, R_DOT, R
from autopilot.core.model import Vec, VehicleModel
from autopilot.core.reference import Reference, ReferenceFn, trajectory
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet

CONTROLLERS = tuple(config.CONTROLLER_KINDS)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    thrust: Vec  # N, after saturation: what is commanded to the thrusters
    saturated: NDArray[np.bool_]  # per thruster
    tau: Vec  # controller's desired generalised force
    ref: Reference
    K1: Vec  # NaN for controllers without adaptive gains
    s: Vec  # NaN for controllers without a sliding surface
    finite: bool  # False: the controller produced a non-finite tau; thrust is zero


@dataclass(frozen=True, slots=True)
class HeadingState:
    """The current-aware heading the loop flies: psi_d, psi_dot_d, psi_ddot_d."""

    psi: float
    r: float
    r_dot: float


class ControllerState:
    """The controller's adaptive gain K1, read and written in the loop's state vector."""

    def __init__(self, X: Vec) -> None:
        self._X = X

    @property
    def K1(self) -> Vec:
        return self._X[control.K1:control.K1 + 6].copy()

    @K1.setter
    def K1(self, value: Vec) -> None:
        self._X[control.K1:control.K1 + 6] = value


class ControlLoop:
    def __init__(self, params: ParamSet, controller: str = "antsmc",
                 trajectory_name: str = "paper-helix") -> None:
        self.controller_name = controller
        self.trajectory_name = trajectory_name
        self._configure(params)
        self.X = np.zeros(control.N_X)
        control.init_state(self.P, self.G, self.X)
        self.ctrl = ControllerState(self.X)
        self._T, self._sat, self._tau = np.zeros(6), np.zeros(6), np.zeros(6)
        self._no_override = np.full(6, np.nan)
        self.t0 = 0.0
        self._ref: ReferenceFn | None = None

    def _configure(self, params: ParamSet) -> None:
        self._params = params
        self.model: VehicleModel = config.vehicle_model(params)
        self.geom: ThrusterGeometry = config.thruster_geometry(params)
        self.P = config.control_vector(params, self.controller_name)
        self.G = gains_matrix(config.antsmc_gains(params))

    @property
    def started(self) -> bool:
        return self._ref is not None

    @property
    def heading(self) -> HeadingState | None:
        """The current-aware heading while it steers (GUID_CUR_HDG), else None."""
        if self.X[control.HDG_ON] == 0.0:
            return None
        h = self.X[control.HEADING:]
        return HeadingState(float(h[PSI]), float(h[R]), float(h[R_DOT]))

    def allow_tilt(self, allowed: bool) -> None:
        """Whether the tilt authority (ATT_TILT_ENABLE, issue 18) may act at the next steps:
        the vehicle allows it where it flies a position and nobody gives the attitude
        (POSHOLD, GUIDED position targets, AUTO); elsewhere a tilt in progress returns to the
        reference through its filter."""
        self.P[control.TILT_ALLOWED] = 1.0 if allowed else 0.0

    def mix(self, tau: Vec) -> tuple[Vec, NDArray[np.bool_]]:
        """The mixer alone (MANUAL: pilot forces straight to the thrusters)."""
        control.mix_only(self.P, self.geom.B, self.geom.B_inv,
                         np.ascontiguousarray(tau, dtype=float), self._T, self._sat)
        return self._T.copy(), self._sat != 0.0

    def start(self, t0: float, eta0: Vec) -> None:
        """Begin tracking at time t0 from pose eta0 (fresh controller state)."""
        control.init_state(self.P, self.G, self.X)
        self.t0 = t0
        self._ref = trajectory(self.trajectory_name, np.array(eta0, dtype=float))

    def set_params(self, params: ParamSet) -> None:
        """New parameters take effect at the next step; controller states (K1, integral, the
        observer's and the heading's) stay."""
        self._configure(params)

    @property
    def adaptive(self) -> bool:
        """Whether the controller has an adaptive gain K1 (the ANTSMC; PID logs K1 as NaN)."""
        return self.controller_name == "antsmc"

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
        r = np.array((ref.eta, ref.eta_dot, ref.eta_ddot), dtype=float)
        override = self._no_override
        if tau_override:
            override = override.copy()
            for axis, value in tau_override.items():
                override[axis] = value
        X = self.X
        finite = control.control_step(self.P, self.G, self.geom.B, self.geom.B_inv, X,
                                      np.ascontiguousarray(eta, dtype=float),
                                      np.ascontiguousarray(nu, dtype=float), r, float(t),
                                      bool(heading_free), override, self._T, self._sat,
                                      self._tau)
        return ControlOutput(self._T.copy(), self._sat != 0.0, self._tau.copy(),
                             Reference(r[0], r[1], r[2]),
                             X[control.K1_K:control.K1_K + 6].copy(),
                             X[control.S:control.S + 6].copy(), bool(finite))


def warm_up() -> None:
    """Compile the control step and the mixer, or load them from the cache, before the first
    navigation sample (uuv-autopilot calls it before it reports ready): a first call compiles
    for seconds, and must not land on the control path."""
    zero = np.zeros(6)
    for controller in CONTROLLERS:
        loop = ControlLoop(ParamSet(), controller, "hold")
        loop.step(0.0, zero, zero)
        loop.step_ref(0.01, zero, zero, Reference(zero, zero, zero), {2: 0.0})
        loop.mix(zero)
    warm_python_callers()


def warm_python_callers() -> None:
    """The compiled functions the vehicle and its links call from Python, each at the types
    they are called with: telemetry's R(Theta) and T^-1 (LOCAL_POSITION_NED, ATTITUDE_TARGET),
    GUIDED's frames, the vehicle's eta_dot and ACRO rates, the heading wraps (CONDITION_YAW,
    ACRO, the estimator's magnetometer). On a fresh install each would compile on its first
    call, in the control loop (measured: a clean-clone CI run's ESCs timed out twice, 12
    timeouts for 6, in the stack test that expects one)."""
    eta = np.zeros(6)
    tr = dyn.trig(eta)
    dyn.R_matrix(eta)
    dyn.eta_dot(tr, eta)
    dyn.euler_rates(tr, 0.0, 0.0, 0.0)
    dyn.J_inv_mul(tr, eta)
    wrap(0.0)
