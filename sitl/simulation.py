"""In-process simulation: plant + current + autopilot core (reference, controller, mixer).

No I/O and no clocks: this is what ``uuv-sim`` runs, and what campaigns call in a loop.
Step k: reference at t_k -> controller -> mixer (saturation) -> plant over [t_k, t_k + dt)
with the current v_c[k]; row k of the result holds the state at t_k and what was applied over
that step (the CSV contract of ``autopilot.links.csv_log``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.core.allocation import ThrusterGeometry, mix
from autopilot.core.antsmc import Antsmc
from autopilot.core.model import Vec, VehicleModel
from autopilot.core.pid import ComputedTorquePid
from autopilot.core.plant import INTEGRATORS
from autopilot.core.reference import ReferenceFn, trajectory
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.current_source import CurrentSource

CONTROLLERS = ("antsmc", "pid")
INTEGRATOR_NAMES = ("euler", "rk4")


class SimulationDiverged(RuntimeError):
    """The state became non-finite (for example pitch reached the Euler singularity)."""


@dataclass(frozen=True)
class SimResult:
    t: Vec  # (N,) s
    eta: Vec  # (N, 6)
    nu: Vec  # (N, 6)
    eta_d: Vec  # (N, 6)
    thrust: Vec  # (N, 6) N, applied (after saturation)
    saturated: Vec  # (N, 6) bool
    K1: Vec  # (N, 6), NaN for controllers without adaptive gains
    s: Vec  # (N, 6), NaN for controllers without a sliding surface
    vc_ned: Vec  # (N, 3) m/s
    dt: float
    controller: str
    seed: int


def make_controller(name: str, model: VehicleModel, params: ParamSet) -> Antsmc | ComputedTorquePid:
    if name == "antsmc":
        return Antsmc(model, config.antsmc_gains(params))
    if name == "pid":
        return ComputedTorquePid(model, config.pid_gains(params))
    raise ValueError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")


def simulate(
    params: ParamSet,
    duration: float,
    controller: str = "antsmc",
    scenario: str = "paper-helix",
    eta0: Vec | None = None,
    nu0: Vec | None = None,
) -> SimResult:
    """Run one simulation of ``duration`` seconds at the step SIM_DT."""
    dt = params["SIM_DT"]
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f"duration {duration:g} s is shorter than one step of {dt:g} s")
    model = config.vehicle_model(params)
    geom: ThrusterGeometry = config.thruster_geometry(params)
    ctrl = make_controller(controller, model, params)
    step = INTEGRATORS[INTEGRATOR_NAMES[int(params["SIM_INTEG"])]]
    seed = int(params["SIM_SEED"])
    current = CurrentSource(config.current_params(params), seed, dt)
    eta = np.zeros(6) if eta0 is None else np.array(eta0, dtype=float)
    nu = np.zeros(6) if nu0 is None else np.array(nu0, dtype=float)
    ref_fn: ReferenceFn = trajectory(scenario, eta)

    out = {k: np.empty((n, 6)) for k in ("eta", "nu", "eta_d", "thrust", "K1", "s")}
    sat_log = np.zeros((n, 6), dtype=bool)
    vc_log = np.empty((n, 3))
    t = np.arange(n) * dt
    saturated = False
    for k in range(n):
        ref = ref_fn(t[k])
        try:
            tau = ctrl.update(eta, nu, ref, dt, saturated)
        except np.linalg.LinAlgError:
            raise SimulationDiverged(f"controller model singular at t = {t[k]:.2f} s") from None
        mixed = mix(geom, tau)
        saturated = bool(mixed.saturated.any())
        vc = current.velocity_ned()
        out["eta"][k], out["nu"][k], out["eta_d"][k] = eta, nu, ref.eta
        out["thrust"][k], out["K1"][k], out["s"][k] = mixed.thrust, ctrl.K1_k, ctrl.s
        sat_log[k], vc_log[k] = mixed.saturated, vc
        eta, nu = step(model, eta, nu, geom.B @ mixed.thrust, vc, dt)
        current.advance()
        if not (np.isfinite(eta).all() and np.isfinite(nu).all()):
            raise SimulationDiverged(f"state became non-finite at t = {t[k] + dt:.2f} s")
    return SimResult(t=t, saturated=sat_log, vc_ned=vc_log, dt=dt, controller=controller,
                     seed=seed, **out)
