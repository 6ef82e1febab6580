"""Angle wrapping (ERRATA 15: angle errors are wrapped to (-pi, pi]).

One formula, two forms: ``wrap`` for a float (compiled, inlined into the control law, the
metrics and the current-aware heading) and ``wrap_to_pi`` for arrays (guidance, the reference
model, missions, logs), the same operations elementwise, so both give the same bits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from autopilot.core.jit import njit_inline


@njit_inline
def wrap(a: float) -> float:
    """a wrapped to (-pi, pi] (ERRATA 15); C fmod is exact."""
    w = np.fmod(a + math.pi, 2.0 * math.pi)
    if w < 0.0:
        w += 2.0 * math.pi
    w -= math.pi
    return w + 2.0 * math.pi if w <= -math.pi else w


def wrap_to_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """``wrap`` elementwise: angles wrapped to the half-open interval (-pi, pi].

    ``-pi`` maps to ``+pi`` so that the interval is half-open on the left, as ERRATA 15
    requires; every other value keeps its representative in that interval.
    """
    a = np.asarray(angle, dtype=float)
    w = np.fmod(a + math.pi, 2.0 * math.pi)
    w = np.where(w < 0.0, w + 2.0 * math.pi, w) - math.pi
    return np.where(w <= -math.pi, w + 2.0 * math.pi, w)
