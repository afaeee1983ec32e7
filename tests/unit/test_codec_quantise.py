"""The codec's one rounding (protocols.can_codec.quantise) and its compiled twin.

References: round half away from zero as C's lround() defines it, computed here with
Python's decimal module (ROUND_HALF_UP rounds ties away from zero), then clamped to
the signal's raw limits; and the Python function itself for the compiled kernel,
which the express ticks call for THRUST_CMD (bit for bit, or the fast path would
drift from the Python path).
"""

from decimal import ROUND_HALF_UP, Decimal

import numpy as np
import pytest

from protocols import can_codec
from protocols.can_codec import CanCodec, quantise

CODEC = CanCodec()


def _reference(x: float, factor: float, offset: float, lo: int, hi: int) -> int:
    q = (x - offset) / factor                        # the same float quotient
    r = int(Decimal(q).to_integral_value(rounding=ROUND_HALF_UP))
    return min(max(r, lo), hi)


def test_quantise_rounds_ties_away_from_zero_and_clamps():
    thrust = CODEC.signal("THRUST_CMD", "thrust")
    f, o, lo, hi = thrust.factor, thrust.offset, thrust.raw_min, thrust.raw_max
    assert quantise(2.5 * f + o, f, o, lo, hi) == _reference(2.5 * f + o, f, o, lo, hi)
    assert quantise(2.5, 1.0, 0.0, -10, 10) == 3 and quantise(-2.5, 1.0, 0.0, -10, 10) == -3
    assert quantise(1e300, 1.0, 0.0, -10, 10) == 10 and quantise(-1e300, 1.0, 0.0, -10, 10) == -10
    rng = np.random.default_rng(np.random.SeedSequence(12))
    for _ in range(2000):
        x = float(rng.uniform(-1.2, 1.2)) * (hi - lo) * f
        assert quantise(x, f, o, lo, hi) == _reference(x, f, o, lo, hi)


def test_from_physical_is_quantise_and_refuses_out_of_range_without_clamp():
    thrust = CODEC.signal("THRUST_CMD", "thrust")
    top = thrust.raw_max * thrust.factor + thrust.offset
    assert CODEC.from_physical("THRUST_CMD", {"thrust": 2 * top})["thrust"] == thrust.raw_max
    with pytest.raises(ValueError, match="THRUST_CMD.thrust"):
        CODEC.from_physical("THRUST_CMD", {"thrust": 2 * top}, clamp=False)
    with pytest.raises(KeyError, match="no signal 'thrus'"):
        CODEC.signal("THRUST_CMD", "thrus")


def test_compiled_kernel_equals_python_function_bit_for_bit():
    kernel = can_codec.quantise_kernel
    rng = np.random.default_rng(np.random.SeedSequence(13))
    for name in ("THRUST_CMD", "MTQ_CMD", "WHEEL_TORQUE_CMD_0"):
        for s in CODEC.messages[name].signals:
            if s.factor == 1.0 and s.offset == 0.0:
                continue                                 # a flag or counter, not a scaled value
            span = (s.raw_max - s.raw_min) * s.factor
            xs = list(rng.uniform(-0.6, 0.6, 500) * span) + [(k + 0.5) * s.factor + s.offset for k in range(-5, 5)]
            for x in xs:
                assert kernel(x, s.factor, s.offset, float(s.raw_min), float(s.raw_max)) == \
                    quantise(x, s.factor, s.offset, s.raw_min, s.raw_max)
