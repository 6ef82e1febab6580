"""Water current model, eqs. (16)-(18) with ERRATA 8. Pure: the noise sample is an input.

First-order Gauss-Markov speed, discretised with forward Euler at the simulation step:
``U_c[k+1] = U_c[k] + dt (-mu U_c[k] + w_k)``, ``w_k ~ N(0, sigma^2)``, ``V_c = U_c + kappa``;
direction fixed by the angles alpha_c, beta_c of eq. (18).

``gauss_markov_step``, ``speed`` and ``ned`` are the equations, compiled scalar functions
(``autopilot.core.jit``) that the in-process kernel (``sitl.kernel``) inlines and
``sitl.current_source`` calls; ``current_speed`` and ``current_ned`` are them for the
parameter dataclass and numpy callers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from autopilot.core.jit import njit_inline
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


@njit_inline
def gauss_markov_step(U_c: float, w: float, mu: float, dt: float) -> float:
    """One forward-Euler step of eq. (16): U_c_dot = -mu U_c + w."""
    return U_c + dt * (-mu * U_c + w)


@njit_inline
def speed(model: float, kappa: float, U_c: float) -> float:
    """V_c of eq. (17) for the CurrentModel code ``model``: 0 (OFF), kappa (CONSTANT) or
    U_c + kappa (GAUSS_MARKOV)."""
    if model == 0.0:
        return 0.0
    if model == 1.0:
        return kappa
    return U_c + kappa


@njit_inline
def ned(V_c: float, cos_alpha: float, cos_beta: float, sin_beta: float, sin_alpha: float
        ) -> tuple[float, float, float]:
    """Linear part of eq. (18): current velocity in NED (m/s), from the direction's cosines
    and sines (computed once per run)."""
    return V_c * cos_alpha * cos_beta, V_c * sin_beta, V_c * sin_alpha * cos_beta


def current_speed(params: CurrentParams, U_c: float) -> float:
    """V_c of eq. (17) for the configured model (``speed``)."""
    return speed(float(params.model), params.kappa, U_c)


def current_ned(V_c: float, alpha_c: float, beta_c: float) -> Vec:
    """Linear part of eq. (18) as an array (``ned``)."""
    return np.array(ned(V_c, math.cos(alpha_c), math.cos(beta_c), math.sin(beta_c),
                        math.sin(alpha_c)))
