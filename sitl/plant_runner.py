"""The simulated vehicle: plant state, integrator and water current, advanced one step at a time.

Used by the in-process simulation (``uuv-sim``) and the SITL process (``uuv-sitl``), so both
integrate exactly the same equations with the same current realisation.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import scalar
from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.model import Vec, VehicleModel
from autopilot.core.plant import INTEGRATORS
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.current_source import CurrentSource

INTEGRATOR_NAMES = ("euler", "rk4")


class SimulationDiverged(RuntimeError):
    """The state became non-finite (for example pitch reached the Euler singularity)."""


class PlantRunner:
    def __init__(self, params: ParamSet, eta0: Vec | None = None, nu0: Vec | None = None,
                 fast: bool = True) -> None:
        """``fast``: the scalar plant of ``autopilot.core.scalar``; False: ``plant.py``."""
        self.dt = params["SIM_DT"]
        self.model: VehicleModel = config.vehicle_model(params)
        self.geom: ThrusterGeometry = config.thruster_geometry(params)
        self.integrator_name = INTEGRATOR_NAMES[int(params["SIM_INTEG"])]
        self._step = INTEGRATORS[self.integrator_name]
        self._scalar = scalar.ScalarModel(self.model) if fast else None
        self._scalar_step = scalar.INTEGRATORS[self.integrator_name]
        self._mixer = scalar.ScalarMixer(self.geom)
        self.seed = int(params["SIM_SEED"])
        self.current = CurrentSource(config.current_params(params), self.seed, self.dt)
        self.eta = np.zeros(6) if eta0 is None else np.array(eta0, dtype=float)
        self.nu = np.zeros(6) if nu0 is None else np.array(nu0, dtype=float)
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.dt

    def current_ned(self) -> Vec:
        """Current velocity (NED, m/s) applied over the coming step."""
        return self.current.velocity_ned()

    def step(self, thrust: Vec | list[float]) -> None:
        """Advance one step with the thrusts (N) held over [t, t + dt)."""
        vc = self.current.velocity_ned()
        if self._scalar is not None:
            T = thrust.tolist() if isinstance(thrust, np.ndarray) else thrust
            e, n = self._scalar_step(self._scalar, self.eta.tolist(), self.nu.tolist(),
                                     self._mixer.wrench(T), vc.tolist(), self.dt)
            finite = all(map(math.isfinite, e)) and all(map(math.isfinite, n))
            eta, nu = np.array(e), np.array(n)
        else:
            eta, nu = self._step(self.model, self.eta, self.nu,
                                 self.geom.B @ np.asarray(thrust, dtype=float), vc, self.dt)
            finite = bool(np.isfinite(eta).all() and np.isfinite(nu).all())
        self.current.advance()
        self.k += 1
        if not finite:
            raise SimulationDiverged(f"state became non-finite at t = {self.t:.2f} s")
        self.eta, self.nu = eta, nu
