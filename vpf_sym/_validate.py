"""Front-door validation of user arrays: one-line errors naming the argument and the shape."""

from __future__ import annotations

import numpy as np

from vpf_sym.exceptions import InputError


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``n`` (any length if ``n`` is None).

    Raises:
        InputError: wrong shape or non-finite entries; the message names ``name``.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a vector of numbers, got {value!r}") from e
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = f"({n},)" if n is not None else "(n,)"
        raise InputError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def as_points(name: str, value, dim: int) -> np.ndarray:
    """Return ``value`` as a finite ``(m, dim)`` float array; one point ``(dim,)`` gives m=1.

    Raises:
        InputError: wrong shape or non-finite entries.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be an array of numbers, got {value!r}") from e
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{name} must have shape (m, {dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite")
    return arr
