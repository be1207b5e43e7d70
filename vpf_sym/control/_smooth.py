"""Smooth steps and ramps used by the steering magnitudes and switches (private)."""

from __future__ import annotations

import numpy as np


def smoothstep(t) -> np.ndarray:
    """Quintic ``6t^5 - 15t^4 + 10t^3`` on [0, 1] (0 below, 1 above): C^2."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


def ramp_down(q, a: float, b: float, kind: str = "smooth") -> np.ndarray:
    """1 for ``q <= a``, 0 for ``q >= b``, linear or quintic in between."""
    t = (np.asarray(q, dtype=float) - a) / (b - a)
    if kind == "linear":
        return 1.0 - np.clip(t, 0.0, 1.0)
    return 1.0 - smoothstep(t)


def step(q, center: float, width: float) -> np.ndarray:
    """Smooth step ``h``: 0 for ``q <= center - width``, 1 for ``q >= center + width``."""
    return smoothstep((np.asarray(q, dtype=float) - center + width) / (2.0 * width))
