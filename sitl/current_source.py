"""Seeded water-current source for simulations: the random part of eqs. (16)-(18).

The core's current model is pure (the noise sample is an input); this class owns the seeded
generator so that a run is reproducible from SIM_SEED (ERRATA 8).
"""

from __future__ import annotations

import numpy as np

from autopilot.core.currents import CurrentModel, CurrentParams, current_ned, current_speed
from autopilot.core.currents import gauss_markov_step as _gm_step
from autopilot.core.model import Vec


class CurrentSource:
    """Yields v_c,NED for step k, then advances U_c with one noise sample w_k ~ N(0, sigma^2)."""

    def __init__(self, params: CurrentParams, seed: int, dt: float) -> None:
        self.params = params
        self.dt = dt
        self.rng = np.random.default_rng(seed)
        self.U_c = 0.0  # U_c(0) = 0, so V_c(0) = kappa

    @property
    def speed(self) -> float:
        return current_speed(self.params, self.U_c)

    def velocity_ned(self) -> Vec:
        p = self.params
        return current_ned(self.speed, p.alpha_c, p.beta_c)

    def advance(self) -> None:
        p = self.params
        if p.model == CurrentModel.GAUSS_MARKOV:
            w = p.sigma * self.rng.standard_normal()
            self.U_c = _gm_step(self.U_c, w, p.mu, self.dt)
