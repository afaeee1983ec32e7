"""The compiled pieces every sensor kernel is made of, and how a sensor's blocks are laid out.

Each sensor model owns one compiled per-sample kernel, ``<device>_sample_kernel(model,
data, truth..., rand..., out)``, over a frozen *model* block (numpy structured array of
one record: gains, quantisation, fields of view, ...) built once from its parameters
and a mutable *data* block (the cursors into its pre-drawn error blocks, the inputs
other devices set), in the MjModel/MjData manner of `plant.block`; the device class
calls that kernel for every sample, and a compiled tick loop can call the same one.
This module owns what those kernels share: the block layout from a table of named
fields (`block_dtype`), the error model's per-sample step (`measure_into`: the
linear part through BLAS exactly as `sensors.errors.measure` computes it, plus the
sample's row of pre-drawn errors) and the integer conversion (`quantise_into`: round
to the nearest LSB, ties to even, clamp to the signal's range, as
`sensors.errors.to_counts`). The pre-drawn errors themselves (drift, noise, fault
offsets) stay in `sensors.errors`, refilled in Python before a kernel reads them
(`sensors.errors.ensure_block`); the frame-level faults stay in `sensors.faults`,
applied to the frames a kernel's counts make. A kernel writes its counts into a block
of named int64 fields (`out`), which the device turns into its CAN signals.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import CountField

# a count field's three model values: LSB (physical units per count), raw minimum, raw maximum
COUNT_FIELD_PARTS = (("lsb", np.float64), ("lo", np.int64), ("hi", np.int64))


def block_dtype(fields) -> np.dtype:
    """Structured dtype from (name, shape, dtype, meaning) rows; a count field's rows come
    from `count_rows`. Names are checked unique, so two kernels never share a slot."""
    names = [f[0] for f in fields]
    if len(set(names)) != len(names):
        raise ValueError(f"block fields defined twice: {sorted({n for n in names if names.count(n) > 1})}")
    return np.dtype([(name, dtype, shape) if shape else (name, dtype) for name, shape, dtype, _ in fields])


def count_rows(prefix: str, meaning: str) -> tuple:
    """The model rows of one integer signal kind: <prefix>_lsb, <prefix>_lo, <prefix>_hi."""
    return tuple((f"{prefix}_{part}", (), dtype, f"{meaning}: {part}") for part, dtype in COUNT_FIELD_PARTS)


def fill_count(model: np.ndarray, prefix: str, field: CountField) -> None:
    """Write a `CountField` into the model record's <prefix>_lsb/_lo/_hi."""
    model[f"{prefix}_lsb"] = field.lsb
    model[f"{prefix}_lo"] = field.lo
    model[f"{prefix}_hi"] = field.hi


def new_block(dtype: np.dtype) -> np.ndarray:
    """A zeroed block of one record (kernels take the array and work on its record 0,
    so their writes land in the caller's memory)."""
    return np.zeros(1, dtype=dtype)


def freeze(block: np.ndarray) -> np.ndarray:
    """A model block, read-only from now on (the spec is frozen, its block too)."""
    block.flags.writeable = False
    return block


def out_values(out: np.ndarray) -> list[int]:
    """A kernel's counts block as plain ints, in field order (one call, not one per field)."""
    return out.view(np.int64).tolist()


@njit(cache=True)
def measure_into(gain, x, rand, row, y):
    """y = gain·x + rand[row] (the reported physical value of one sample, as
    `sensors.errors.measure` computes it: the product through BLAS, then the sample's
    pre-drawn errors); returns the next row."""
    np.dot(gain, x, y)
    for i in range(y.shape[0]):
        y[i] += rand[row, i]
    return row + 1


@njit(cache=True)
def quantise_into(y, lsb, lo, hi, out):
    """Counts of y into out[:len(y)]: nearest LSB, ties to even (Python's round),
    clamped to [lo, hi]; True if any value was clamped. A NaN reads 0 and counts as
    clamped (a reading the device cannot represent)."""
    saturated = False
    for i in range(y.shape[0]):
        c = np.rint(y[i] / lsb)
        if c != c:
            out[i] = 0
            saturated = True
        elif c > hi:
            out[i] = hi
            saturated = True
        elif c < lo:
            out[i] = lo
            saturated = True
        else:
            out[i] = int(c)
    return saturated
