"""Argument checks for the public API: every message names the argument and the bad value."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import numpy.typing as npt

Shape = tuple[Optional[int], ...]   # None matches any size; Optional, as Python 3.9 runs this line


def _first_bad(mask: npt.NDArray[np.bool_]) -> tuple[int, ...]:
    index = np.argwhere(mask)[0]
    return tuple(int(i) for i in index)


def float_array(value: npt.ArrayLike, name: str, shape: Shape, *, finite: bool = True,
                dtype: npt.DTypeLike = np.float32) -> npt.NDArray[Any]:
    """`value` as a C-contiguous float32 array of `shape` (None entries match any size).

    A scalar or a shorter array is broadcast to `shape` when that is unambiguous.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be numeric, got {type(value).__name__}: {error}") from None
    concrete = _concrete(shape, array.shape)
    if array.shape != concrete:
        try:
            array = np.broadcast_to(array, concrete)
        except ValueError:
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {array.shape}") from None
    if array.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, array.shape)):
        raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        at = _first_bad(~np.isfinite(array))
        raise ValueError(f"{name} must be finite, got {array[at]} at index {at if len(at) > 1 else at[0]}")
    result = np.asarray(array, dtype=dtype, order="C")
    if finite and not np.all(np.isfinite(result)):
        at = _first_bad(~np.isfinite(result))
        raise ValueError(f"{name} overflows {np.dtype(dtype).name} at index {at if len(at) > 1 else at[0]}: {array[at]}")
    return result


def require(condition: npt.ArrayLike, name: str, rule: str, values: npt.ArrayLike | None = None) -> None:
    """Raises ValueError('name must rule, got v at index i') unless `condition` holds everywhere."""
    if condition is True or condition is np.True_:  # a scalar check: numpy's all() costs ~5 us a call
        return
    ok = np.asarray(condition)
    if ok.all():
        return
    if values is None or np.ndim(values) == 0:
        got = "" if values is None else f", got {values}"
        raise ValueError(f"{name} must {rule}{got}")
    at = _first_bad(~np.broadcast_to(ok, np.shape(values)))
    index = at if len(at) > 1 else at[0]
    raise ValueError(f"{name} must {rule}, got {np.asarray(values)[at]} at index {index}")


def int_array(value: npt.ArrayLike, name: str, shape: Shape, dtype: npt.DTypeLike = np.int64) -> npt.NDArray[Any]:
    """`value` as a C-contiguous integer array of `shape`; floats must be whole numbers."""
    raw = np.asarray(value)
    if raw.dtype == bool or not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.floating)):
        if raw.size or raw.dtype == bool:
            raise TypeError(f"{name} must be integers, got dtype {raw.dtype}")
    if np.issubdtype(raw.dtype, np.floating):
        if not np.all(np.isfinite(raw)) or not np.all(raw == np.round(raw)):
            raise ValueError(f"{name} must be whole numbers, got {raw}")
    concrete = _concrete(shape, raw.shape)
    if raw.shape != concrete:
        try:
            raw = np.broadcast_to(raw, concrete)
        except ValueError:
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {raw.shape}") from None
    if raw.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, raw.shape)):
        raise ValueError(f"{name} must have shape {_shape_text(shape)}, got {raw.shape}")
    info = np.iinfo(dtype)
    if raw.size and (raw.min() < info.min or raw.max() > info.max):
        raise ValueError(f"{name} must fit in {np.dtype(dtype).name}, got values in [{raw.min()}, {raw.max()}]")
    return np.asarray(raw, dtype=dtype, order="C")


def _concrete(shape: Shape, given: tuple[int, ...]) -> tuple[int, ...]:
    """`shape` with each None taken from `given`, aligned from the right as numpy broadcasts
    (a missing leading axis counts 1: one (3,) triple fits (None, 3) as (1, 3))."""
    offset = len(shape) - len(given)
    return tuple((given[i - offset] if i - offset >= 0 else 1) if s is None else s for i, s in enumerate(shape))


def _shape_text(shape: Shape) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
