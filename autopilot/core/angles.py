"""Angle helpers (ERRATA 15: angle tracking errors are wrapped to (-pi, pi])."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_to_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to the half-open interval (-pi, pi].

    ``-pi`` maps to ``+pi`` so that the interval is half-open on the left, as ERRATA 15
    requires; every other value keeps its representative in that interval.
    """
    a = np.asarray(angle, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi  # in [-pi, pi)
    return np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)
