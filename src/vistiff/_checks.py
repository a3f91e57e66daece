"""Argument validation shared by every layer: fail early, name the argument."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vistiff.errors import InvalidArgumentError, NotSPDError


def _short(value: Any) -> str:
    text = np.array2string(np.asarray(value), precision=4, threshold=12)
    return text if len(text) < 120 else text[:117] + "..."


def finite_array(name: str, value: Any, shapes: tuple[tuple[int, ...], ...]) -> np.ndarray:
    """Return ``value`` as a new float64 array, checking its shape and finiteness.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        The value to check.
    shapes : tuple of tuple of int
        Allowed shapes.

    Raises
    ------
    InvalidArgumentError
        If the value is not numeric, has another shape, or holds NaN/inf.
    """
    if isinstance(value, bool) or (isinstance(value, np.ndarray) and value.dtype == bool):
        raise InvalidArgumentError(f"{name} must be numeric, got a boolean {value!r}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(
            f"{name} must be a numeric array of shape {' or '.join(map(str, shapes))}, "
            f"got {value!r}"
        ) from exc
    if arr.shape not in shapes:
        raise InvalidArgumentError(
            f"{name} must have shape {' or '.join(map(str, shapes))}, got shape {arr.shape}"
        )
    # The method, not np.all: its dispatch costs more than the check on the small arrays
    # that every Command and controller setter passes through here.
    if not np.isfinite(arr).all():
        raise InvalidArgumentError(f"{name} must be finite (no NaN/inf), got {_short(arr)}")
    return arr


def finite_scalar(name: str, value: Any, low: float = -np.inf, high: float = np.inf,
                  low_open: bool = False) -> float:
    """Return ``value`` as a float in ``[low, high]`` (``(low, high]`` if ``low_open``)."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be a number, got a boolean {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be a number, got {value!r}") from exc
    bad_low = x <= low if low_open else x < low
    if not np.isfinite(x) or bad_low or x > high:
        bracket = "(" if low_open else "["
        raise InvalidArgumentError(f"{name} must be finite and in {bracket}{low}, {high}], got {x}")
    return x


def positive_int(name: str, value: Any, zero: bool = False, minimum: int | None = None) -> int:
    """An int ≥ 1 (≥ 0 with ``zero``, ≥ ``minimum`` if given); bools and non-integers are
    rejected."""
    low = minimum if minimum is not None else (0 if zero else 1)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        kind = ("non-negative" if zero else "positive") if minimum is None else f"≥ {low}"
        raise InvalidArgumentError(f"{name} must be a {kind} int, got {_short(value)}")
    return int(value)


def known_keys(what: str, given: dict, known: set[str] | frozenset[str]) -> dict:
    """``given`` unchanged if all its keys are in ``known``, else a clear error."""
    unknown = set(given) - set(known)
    if unknown:
        raise InvalidArgumentError(f"unknown {what} option(s) {sorted(unknown)}; "
                                   f"valid: {sorted(known)}")
    return given


def unit_quaternion(name: str, value: Any) -> np.ndarray:
    """Return ``value`` (w, x, y, z) normalised to unit length; zero norm is an error."""
    q = finite_array(name, value, ((4,),))
    norm = math.sqrt(q.dot(q))  # np.linalg.norm's formula for a vector, without its dispatch
    if norm < 1e-9:
        raise InvalidArgumentError(
            f"{name} must be a quaternion (w, x, y, z) of non-zero norm, got {_short(q)}"
        )
    return q / norm


def spd_matrix(name: str, value: np.ndarray, semidefinite: bool = True,
               rtol: float = 1e-9) -> np.ndarray:
    """Check that a square matrix is symmetric positive (semi-)definite.

    Returns the exactly symmetrised matrix. Raises :class:`NotSPDError` otherwise.
    """
    m = np.asarray(value, dtype=np.float64)
    scale = max(float(np.max(np.abs(m))), 1.0)
    if not np.allclose(m, m.T, rtol=0.0, atol=rtol * scale):
        raise NotSPDError(f"{name} must be symmetric, got {_short(m)}")
    m = 0.5 * (m + m.T)
    lowest = float(np.linalg.eigvalsh(m)[0])
    if lowest < -rtol * scale or (not semidefinite and lowest <= 0.0):
        kind = "positive semi-definite" if semidefinite else "positive definite"
        raise NotSPDError(
            f"{name} must be {kind}; its smallest eigenvalue is {lowest:.4g}: {_short(m)}"
        )
    return m


def stiffness_matrix(name: str, arr: np.ndarray, current: np.ndarray) -> np.ndarray:
    """A (3,), (6,), (3, 3) or (6, 6) stiffness, already finite, as a (6, 6) SPD matrix.

    A (3,) diagonal or (3, 3) block replaces the translational part of ``current``
    (6, 6) and keeps its rotation; (6,) is the full diagonal. N/m and Nm/rad.

    Raises
    ------
    InvalidArgumentError
        Negative diagonal entries, or a matrix that is not symmetric positive semi-definite.
    """
    if arr.ndim == 1:
        if np.any(arr < 0):
            raise InvalidArgumentError(f"{name} must be non-negative, got {arr}")
        out = current.copy()
        n = arr.shape[0]
        out[:n, :] = 0.0
        out[:, :n] = 0.0
        out[np.arange(n), np.arange(n)] = arr
        return out
    arr = spd_matrix(name, arr)
    if arr.shape == (6, 6):
        return arr
    out = current.copy()
    out[:3, :] = 0.0
    out[:, :3] = 0.0
    out[:3, :3] = arr
    return out
