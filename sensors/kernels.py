"""The compiled pieces every sensor kernel is made of, and how a sensor's blocks are laid out.

Each sensor model owns one compiled per-sample kernel, ``<device>_sample_kernel(model,
data, truth..., rand..., out)``, over a frozen *model* block (numpy structured array of
one record: gains, quantisation, fields of view, ...) built once from its parameters
and a mutable *data* block (the cursors into its pre-drawn error blocks, the inputs
other devices set), in the MjModel/MjData manner of `plant.block`; the device class
calls that kernel for every sample, and a compiled tick loop can call the same one.
This module owns the block layout from a table of named fields (`block_dtype`,
`count_rows` for a signal's LSB and range), the small helpers that build and freeze
blocks, and `power` (libm's pow, as Python's ``**``). The error model's per-sample step
and the integer conversion the kernels call are `sensors.errors.measure_into` and
`quantise_into`, the same functions behind `measure` and `to_counts`; the pre-drawn
errors (drift, noise, fault offsets) are refilled in Python before a kernel reads them
(`sensors.errors.ensure_block`); the frame-level faults stay in `sensors.faults`,
applied to the frames a kernel's counts make. A kernel writes its counts into a block
of named int64 fields (``out``), which the device turns into its CAN signals.
"""

from __future__ import annotations

import math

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


@njit(cache=True)
def power(x, y):
    """x ** y through the C library's pow, as Python's float ** computes it. Call it with
    a y read from a block, not a literal: LLVM turns pow(x, 2.0) into x * x, which
    differs from pow in the last bit for about one x in a thousand."""
    return math.pow(x, y)
