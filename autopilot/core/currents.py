"""Water current model, eqs. (16)-(18) with ERRATA 8. Pure: the noise sample is an input.

First-order Gauss-Markov speed, discretised with forward Euler at the simulation step:
``U_c[k+1] = U_c[k] + dt (-mu U_c[k] + w_k)``, ``w_k ~ N(0, sigma^2)``, ``V_c = U_c + kappa``;
direction fixed by the angles alpha_c, beta_c of eq. (18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from autopilot.core.model import Vec


class CurrentModel(IntEnum):
    """Values of the CUR_MODEL parameter."""

    OFF = 0
    CONSTANT = 1  # V_c = kappa
    GAUSS_MARKOV = 2  # the paper's model ("paper")


CURRENT_MODEL_NAMES = {"off": CurrentModel.OFF, "constant": CurrentModel.CONSTANT,
                       "paper": CurrentModel.GAUSS_MARKOV}


@dataclass(frozen=True)
class CurrentParams:
    model: CurrentModel
    mu: float  # 1/s, eq. (16)
    kappa: float  # m/s, eq. (17)
    sigma: float  # m/s^2 per sample, ERRATA 8
    alpha_c: float  # rad, eq. (18)
    beta_c: float  # rad, eq. (18)


def gauss_markov_step(U_c: float, w: float, mu: float, dt: float) -> float:
    """One forward-Euler step of eq. (16): U_c_dot = -mu U_c + w."""
    return U_c + dt * (-mu * U_c + w)


def current_speed(params: CurrentParams, U_c: float) -> float:
    """V_c of eq. (17) for the configured model."""
    if params.model == CurrentModel.OFF:
        return 0.0
    if params.model == CurrentModel.CONSTANT:
        return params.kappa
    return U_c + params.kappa


def current_ned(V_c: float, alpha_c: float, beta_c: float) -> Vec:
    """Linear part of eq. (18): current velocity in NED (m/s)."""
    return np.array(
        [
            V_c * math.cos(alpha_c) * math.cos(beta_c),
            V_c * math.sin(beta_c),
            V_c * math.sin(alpha_c) * math.cos(beta_c),
        ]
    )
