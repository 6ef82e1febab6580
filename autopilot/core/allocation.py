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


# Priority groups of the saturation-aware allocation: roll and pitch first (a UUV that loses
# its attitude loses everything), then depth and heading, then horizontal position.
PRIORITY: tuple[tuple[int, ...], ...] = ((3, 4), (2, 5), (0, 1))


def _largest_step(a: Vec, b: Vec, lim: float) -> float:
    """The largest lam in [0, 1] with |a + lam b| <= lim elementwise (a itself feasible)."""
    lam = 1.0
    for ai, bi in zip(a, b, strict=True):
        room = (lim - ai) if bi > 0.0 else (-lim - ai)  # signed distance to the bound ahead
        if bi != 0.0 and abs(room) < lam * abs(bi):  # (compared, never divided by a tiny bi)
            lam = abs(room) / abs(bi)
    return max(lam, 0.0)


def mix_prioritised(geom: ThrusterGeometry, tau: Vec,
                    priority: tuple[tuple[int, ...], ...] = PRIORITY) -> MixerOutput:
    """Saturation-aware allocation: when B^-1 tau exceeds a thruster's limit, meet tau by
    priority instead of clipping each thruster (which turns the wrench in a direction nobody
    asked for, typically a roll or pitch moment).

    A feasible tau is met exactly. Otherwise the groups are added in order: each group's part
    of tau is scaled by the largest factor that keeps every thruster within its limit (the
    group's direction is kept), and if it had to be scaled, each of its axes then gets what
    room is left, one after the other. So a group is met exactly whenever it is feasible on
    top of the groups before it, and a lower group never takes authority from a higher one.
    Every thrust is within +-thrust_max by construction (the final clip only removes rounding).
    """
    lim = geom.thrust_max
    T_unsat = geom.B_inv @ tau
    if np.abs(T_unsat).max() <= lim:
        return MixerOutput(T_unsat, np.zeros(6, dtype=bool), T_unsat)
    T = np.zeros(6)
    for group in priority:
        idx = list(group)
        part = np.zeros(6)
        part[idx] = tau[idx]
        dT = geom.B_inv @ part
        lam = _largest_step(T, dT, lim)
        T = T + lam * dT
        if lam < 1.0:
            for i in idx:
                rest = (1.0 - lam) * tau[i] * geom.B_inv[:, i]
                T = T + _largest_step(T, rest, lim) * rest
    T = np.clip(T, -lim, lim)
    return MixerOutput(T, np.abs(T) >= lim * (1.0 - 1e-12), T_unsat)


def mix_least_squares(geom: ThrusterGeometry, tau: Vec, weights: Vec) -> MixerOutput:
    """Saturation-aware allocation: the thrusts within +-thrust_max whose wrench is nearest
    to tau in the weighted norm, min sum_j w_j ((B T)_j - tau_j)^2 (box-constrained least
    squares; B is square, so a feasible tau is met exactly: B^-1 tau has zero residual).

    Where per-thruster clipping turns the wrench toward axes nobody asked for, this keeps
    the error where the weights make it cheapest. Solved exactly by the bounded-variable
    least-squares active-set method (Stark and Parker, "Bounded-variable least-squares: an
    algorithm and applications", Computational Statistics 10, 1995): from the clipped
    solution, solve the unconstrained problem in the free thrusters, step back to the first
    bound crossed and fix that thruster, and free a bounded thruster whose gradient points
    inside, until the KKT conditions hold. Six variables: a few iterations.
    """
    lim = geom.thrust_max
    T_unsat = geom.B_inv @ tau
    if np.abs(T_unsat).max() <= lim:
        return MixerOutput(T_unsat, np.zeros(6, dtype=bool), T_unsat)
    sw = np.sqrt(weights)
    A, b = sw[:, None] * geom.B, sw * tau
    T: Vec = np.clip(T_unsat, -lim, lim)
    free = np.abs(T_unsat) < lim
    tol = 1e-12 * (1.0 + float(np.abs(A).max() * lim + np.abs(b).max()))
    for _ in range(60):  # each pass fixes or frees one thruster; 60 is far beyond need
        T = _solve_free(A, b, T, free, lim)
        grad = A.T @ (b - A @ T)  # minus the gradient: where the objective falls
        wants_in = ((T <= -lim) & (grad > tol)) | ((T >= lim) & (grad < -tol))
        if not wants_in.any():
            break
        free[int(np.argmax(np.abs(grad) * wants_in))] = True
    T = np.clip(T, -lim, lim)
    return MixerOutput(T, np.abs(T) >= lim * (1.0 - 1e-12), T_unsat)


def _solve_free(A: Vec, b: Vec, T: Vec, free: NDArray[np.bool_], lim: float) -> Vec:
    """Least squares in the free thrusters (the others held at their bounds), stepping back
    to the first bound crossed and fixing that thruster until the solution is inside."""
    T = T.copy()
    while free.any():
        f = np.flatnonzero(free)
        z = np.linalg.lstsq(A[:, f], b - A[:, ~free] @ T[~free], rcond=None)[0]
        if np.abs(z).max() <= lim:
            T[f] = z
            return T
        step, hit = 1.0, -1
        for k, i in enumerate(f.tolist()):  # the largest step toward z that stays within the box
            d = z[k] - T[i]
            if d != 0.0 and abs(z[k]) > lim:
                room = ((lim if d > 0.0 else -lim) - T[i]) / d
                if room < step:
                    step, hit = max(room, 0.0), i
        T[f] += step * (z - T[f])
        T[hit] = lim if T[hit] > 0.0 else -lim
        free[hit] = False
    return T


ALLOCATORS = {0: mix, 1: mix_prioritised}
