"""Reference trajectories eta_d(t) with analytic first and second derivatives."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.core.jit import njit_inline
from autopilot.core.model import Vec


@dataclass(frozen=True)
class Reference:
    """Desired pose and its derivatives in the inertial frame (chi_1,d, chi_2,d, chi_2,d_dot)."""

    eta: Vec
    eta_dot: Vec
    eta_ddot: Vec


ReferenceFn = Callable[[float], Reference]


@njit_inline
def helix(t: float, ref: Vec) -> None:
    """Eq. (29) completed by ERRATA 11, into ``ref`` (3, 6): eta_d, eta_dot_d, eta_ddot_d.

    x = 2 sin(t/4) + 0.5, y = 2 cos(t/4), z = 2 sin(t/80) + 0.5, phi = theta = psi = 0.
    """
    s4, c4 = math.sin(t / 4.0), math.cos(t / 4.0)
    s80, c80 = math.sin(t / 80.0), math.cos(t / 80.0)
    ref[0, 0], ref[0, 1], ref[0, 2] = 2.0 * s4 + 0.5, 2.0 * c4, 2.0 * s80 + 0.5
    ref[1, 0], ref[1, 1], ref[1, 2] = 0.5 * c4, -0.5 * s4, c80 / 40.0
    ref[2, 0], ref[2, 1], ref[2, 2] = -0.125 * s4, -0.125 * c4, -s80 / 3200.0
    for k in range(3):
        ref[k, 3] = ref[k, 4] = ref[k, 5] = 0.0


def paper_helix(t: float) -> Reference:
    """``helix`` as a Reference."""
    ref = np.empty((3, 6))
    helix(t, ref)
    return Reference(ref[0], ref[1], ref[2])


@njit_inline
def hold_pose(eta0: Vec, ref: Vec) -> None:
    """Hold the pose ``eta0`` (station keeping), into ``ref`` (3, 6): eta_d = eta0, eta_dot_d =
    eta_ddot_d = 0."""
    for i in range(6):
        ref[0, i], ref[1, i], ref[2, i] = eta0[i], 0.0, 0.0


def hold(eta0: Vec) -> ReferenceFn:
    """``hold_pose`` as a ReferenceFn."""
    m = np.empty((3, 6))
    hold_pose(np.array(eta0, dtype=float), m)
    held = Reference(m[0], m[1], m[2])

    def ref(t: float) -> Reference:
        return held

    return ref


def trajectory(name: str, eta0: Vec) -> ReferenceFn:
    """Look up a named trajectory; ``eta0`` is the initial pose (used by ``hold``)."""
    if name == "paper-helix":
        return paper_helix
    if name == "hold":
        return hold(eta0)
    raise ValueError(f"unknown trajectory {name!r} (known: {', '.join(TRAJECTORIES)})")


TRAJECTORIES = ("paper-helix", "hold")
