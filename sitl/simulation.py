"""In-process simulation: the simulated vehicle + the autopilot's control loop, no I/O.

This is what ``uuv-sim`` runs and what campaigns call in a loop. Step k: the control loop sees
the state at t_k -> thrusts (after saturation) -> the plant advances over [t_k, t_k + dt) with
the current v_c[k]. Row k of the result holds exactly that (the CSV contract of
``autopilot.links.csv_log``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core.model import Vec
from autopilot.vehicle.control_loop import CONTROLLERS, ControlLoop
from autopilot.vehicle.param_registry import ParamSet
from sitl.plant_runner import INTEGRATOR_NAMES, PlantRunner, SimulationDiverged

__all__ = ["CONTROLLERS", "INTEGRATOR_NAMES", "SimResult", "SimulationDiverged", "simulate",
           "simulate_python"]


@dataclass(frozen=True)
class SimResult:
    t: Vec  # (N,) s
    eta: Vec  # (N, 6)
    nu: Vec  # (N, 6)
    eta_d: Vec  # (N, 6)
    thrust: Vec  # (N, 6) N, applied (after saturation)
    saturated: NDArray[np.bool_]  # (N, 6)
    K1: Vec  # (N, 6), NaN for controllers without adaptive gains
    s: Vec  # (N, 6), NaN for controllers without a sliding surface
    vc_ned: Vec  # (N, 3) m/s
    dt: float
    controller: str
    seed: int


def simulate(
    params: ParamSet,
    duration: float,
    controller: str = "antsmc",
    scenario: str = "paper-helix",
    eta0: Vec | None = None,
    nu0: Vec | None = None,
    fast: bool = True,
    compiled: bool = False,
) -> SimResult:
    """Run one simulation of ``duration`` seconds at the step SIM_DT.

    ``fast`` uses the scalar paths (``autopilot.core.scalar``); False runs the readable numpy
    reference implementation of every equation. ``compiled`` runs the compiled kernel
    (``sitl/kernel.py``) when it covers the configuration, else the ``fast`` choice.
    """
    from sitl import kernel

    if compiled and kernel.supported(params, controller, scenario):
        return _simulate_compiled(params, duration, scenario, eta0, nu0)
    return simulate_python(params, duration, controller, scenario, eta0, nu0, fast)[0]


def simulate_python(params: ParamSet, duration: float, controller: str = "antsmc",
                    scenario: str = "paper-helix", eta0: Vec | None = None,
                    nu0: Vec | None = None, fast: bool = True) -> tuple[SimResult, PlantRunner]:
    """``simulate`` on the Python paths; also returns the plant after the last step."""
    plant = PlantRunner(params, eta0, nu0, fast)
    n = int(round(duration / plant.dt))
    if n < 1:
        raise ValueError(f"duration {duration:g} s is shorter than one step of {plant.dt:g} s")
    loop = ControlLoop(params, controller, scenario, fast)
    loop.start(0.0, plant.eta)

    out = {k: np.empty((n, 6)) for k in ("eta", "nu", "eta_d", "thrust", "K1", "s")}
    sat_log = np.zeros((n, 6), dtype=bool)
    vc_log = np.empty((n, 3))
    for k in range(n):
        t = plant.t
        try:
            c = loop.step(t, plant.eta, plant.nu)
        except np.linalg.LinAlgError:
            raise SimulationDiverged(f"controller model singular at t = {t:.2f} s") from None
        out["eta"][k], out["nu"][k], out["eta_d"][k] = plant.eta, plant.nu, c.ref.eta
        out["thrust"][k], out["K1"][k], out["s"][k] = c.thrust, c.K1, c.s
        sat_log[k], vc_log[k] = c.saturated, plant.current_ned()
        plant.step(c.thrust)
    return SimResult(t=np.arange(n) * plant.dt, saturated=sat_log, vc_ned=vc_log, dt=plant.dt,
                     controller=controller, seed=plant.seed, **out), plant


def _simulate_compiled(params: ParamSet, duration: float, scenario: str, eta0: Vec | None,
                       nu0: Vec | None) -> SimResult:
    from sitl import kernel

    dt = params["SIM_DT"]
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f"duration {duration:g} s is shorter than one step of {dt:g} s")
    e0 = np.zeros(6) if eta0 is None else np.asarray(eta0, dtype=float)
    n0 = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float)
    seed = int(params["SIM_SEED"])
    done, _, logs = kernel.run_one(params, n, scenario, seed, e0, n0, log=True)
    if done < n:
        raise SimulationDiverged(f"state became non-finite at t = {done * dt:.2f} s")
    return SimResult(t=np.arange(n) * dt, dt=dt, controller="antsmc", seed=seed, **logs)
