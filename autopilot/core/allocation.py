"""Thruster allocation, eq. (10) with ERRATA 12, and the saturating mixer."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from autopilot.core.model import Mat, Vec


@dataclass(frozen=True)
class ThrusterGeometry:
    """Thruster angles (rad) and lever arms (m) of Table 1, and the per-thruster limit (N).

    Only the quantities eq. (10) uses are here; Table 1's direction/tilt beta and epsilon and
    r_vx, r_vz do not enter the printed allocation.
    """

    delta: float
    alpha: float
    gamma: float
    r_hx: float
    r_hy: float
    r_hz: float
    r_vy: float
    thrust_max: float
    B: Mat = field(init=False, repr=False, compare=False)
    B_inv: Mat = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        B = allocation_matrix(self)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "B_inv", np.linalg.inv(B))


def allocation_matrix(geom: ThrusterGeometry) -> Mat:
    """tau = B T, eq. (10) with absolute cosines (ERRATA 12)."""
    cd = abs(math.cos(geom.delta))
    ca = abs(math.cos(geom.alpha))
    cg = abs(math.cos(geom.gamma))
    l1 = geom.r_hy * cg + geom.r_hz * ca
    l2 = geom.r_hy * cg - geom.r_hz * ca
    l3 = geom.r_hx * cg - geom.r_hz * cd
    l4 = geom.r_hx * cg + geom.r_hz * cd
    l5 = geom.r_hx * ca + geom.r_hy * cd
    rvy = geom.r_vy
    return np.array(
        [
            [cd, cd, -cd, -cd, 0.0, 0.0],
            [-ca, ca, -ca, ca, 0.0, 0.0],
            [-cg, -cg, cg, cg, -1.0, -1.0],
            [-l1, l1, l2, -l2, -rvy, rvy],
            [l3, l3, l4, l4, 0.0, 0.0],
            [-l5, l5, l5, -l5, 0.0, 0.0],
        ]
    )


@dataclass(frozen=True)
class MixerOutput:
    thrust: Vec  # N, after saturation
    saturated: NDArray[np.bool_]  # which thrusters were clipped
    thrust_unsat: Vec  # N, B^-1 tau before saturation


def mix(geom: ThrusterGeometry, tau: Vec) -> MixerOutput:
    """Invert eq. (10) and clip every thrust to +-thrust_max."""
    T = geom.B_inv @ tau
    lim = geom.thrust_max
    sat = np.abs(T) > lim
    return MixerOutput(np.clip(T, -lim, lim), sat, T)


def thrust_authority(geom: ThrusterGeometry) -> Vec:
    """Largest pure force/moment per axis: thrust_max times the row sums of |B| (ERRATA 12)."""
    return geom.thrust_max * np.abs(geom.B).sum(axis=1)
