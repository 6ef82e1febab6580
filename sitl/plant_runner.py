"""The simulated vehicle: plant state, integrator and water current, advanced one step at a time.

Used by the SITL process (``uuv-sitl``) and the step-by-step in-process simulation; the plant
step is ``autopilot.core.dynamics.plant_step``, the compiled function the in-process runs and
campaigns call too (``sitl/kernel.py``), with the same current realisation.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core.allocation import ThrusterGeometry, wrench
from autopilot.core.model import Vec, VehicleModel
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.current_source import CurrentSource
from sitl.truth import StepMotion

INTEGRATOR_NAMES = ("euler", "rk4")


class SimulationDiverged(RuntimeError):
    """The state became non-finite (for example pitch reached the Euler singularity)."""


class PlantRunner:
    def __init__(self, params: ParamSet, eta0: Vec | None = None, nu0: Vec | None = None
                 ) -> None:
        self.dt = params["SIM_DT"]
        self.model: VehicleModel = config.vehicle_model(params)
        self.geom: ThrusterGeometry = config.thruster_geometry(params)
        self.integrator_name = INTEGRATOR_NAMES[int(params["SIM_INTEG"])]
        self._m = dyn.model_vector(self.model)
        self._integrator = int(params["SIM_INTEG"])
        self.seed = int(params["SIM_SEED"])
        self.current = CurrentSource(config.current_params(params), self.seed, self.dt)
        # load (or compile) the plant step now, not at the first lockstep step
        dyn.plant_step(self._m, self._integrator, dyn.trig(np.zeros(6)), np.zeros(6),
                       np.zeros(6), wrench(self.geom.B, np.zeros(6)), np.zeros(3), self.dt,
                       np.empty(6), np.empty(6))
        self.eta = np.zeros(6) if eta0 is None else np.array(eta0, dtype=float)
        self.nu = np.zeros(6) if nu0 is None else np.array(nu0, dtype=float)
        self.k = 0
        # the explicit Euler step moves the pose with the step's first nu: the velocity
        # sensors see nu half a step late (StepMotion's lag), RK4's pose needs no lag
        self._lag = 0.5 if self._integrator == 0 else 0.0
        self._nu_before = self.nu
        self._last: tuple[float, Vec, Vec, Vec, Vec, Vec] | None = None

    @property
    def t(self) -> float:
        return self.k * self.dt

    def current_ned(self) -> Vec:
        """Current velocity (NED, m/s) applied over the coming step."""
        return self.current.velocity_ned()

    def step(self, thrust: Vec | list[float]) -> None:
        """Advance one step with the thrusts (N) held over [t, t + dt)."""
        vc = self.current.velocity_ned()
        tau = wrench(self.geom.B, np.ascontiguousarray(thrust, dtype=float))
        eta, nu = np.empty(6), np.empty(6)
        dyn.plant_step(self._m, self._integrator, dyn.trig(self.eta), self.eta, self.nu, tau,
                       vc, self.dt, eta, nu)
        finite = all(map(math.isfinite, eta.tolist())) and all(map(math.isfinite, nu.tolist()))
        self.current.advance()
        self.k += 1
        if not finite:
            raise SimulationDiverged(f"state became non-finite at t = {self.t:.2f} s")
        self._last = (self.t - self.dt, self.eta, self.nu, eta, nu, self._nu_before)
        self._nu_before = self.nu
        self.eta, self.nu = eta, nu

    @property
    def last_step(self) -> StepMotion | None:
        """The motion of the newest step, as the sensors see it (built when asked: the runs
        without sensors do not pay for it)."""
        if self._last is None:
            return None
        t0, eta0, nu0, eta1, nu1, nu_before = self._last
        return StepMotion(t0, self.dt, eta0, nu0, eta1, nu1, nu_before, self._lag)
