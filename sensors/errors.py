"""Per-channel error model and quantisation shared by every emulated sensor.

This module owns what turns a true physical quantity into the number a device reports:
a linear part (mounting, misalignment, scale factor, folded into one matrix), additive
errors (constant bias, turn-on bias, first-order Gauss-Markov drift, random walk, white
noise) and the integer conversion (round to the nearest LSB, clamp to the signal's
range, report saturation). The frozen `ChannelErrorSpec` is built once; the mutable
`ChannelErrorState` holds the drift states, fault offsets and a block of pre-drawn
errors, refilled a few hundred samples at a time so that a sample costs no random-number
call. Every sample consumes the same number of standard normals whatever the settings,
so a fault or a changed noise level never shifts the rest of a device's random stream.
The per-sample step and the integer conversion are compiled (`measure_into`,
`quantise_into`) and are the same functions behind `measure` and `to_counts` and inside
every device's sample kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from scipy.signal import lfilter

BLOCK_SAMPLES = 256  # pre-drawn samples per refill; fixed so the stream layout is fixed


def gm_allan_peak_factor() -> float:
    """max over τ of σ_A(τ)/σ for a first-order Gauss-Markov process of std σ.

    Allan variance of an exponentially correlated process, autocorrelation σ² e^(−|t|/T)
    (IEEE Std 952-1997, annex C; El-Sheimy, Hou & Niu 2008, eq. 14):
        σ_A²(τ) = (σ² T²/τ²) (2τ/T − 3 + 4 e^(−τ/T) − e^(−2τ/T)),
    maximal at τ ≈ 1.89 T where σ_A ≈ 0.617 σ.
    """
    x = np.linspace(1.0, 3.0, 2001)
    avar = (2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2
    return float(np.sqrt(avar.max()))


# Flicker (bias-instability) floor of the Allan deviation: σ_A = B·sqrt(2 ln 2 / π)
# (IEEE Std 952-1997, table C.1), i.e. 0.664·B.
FLICKER_FLOOR_FACTOR = float(np.sqrt(2 * np.log(2) / np.pi))


def gm_sigma_for_bias_instability(b: float) -> float:
    """Stationary σ of the Gauss-Markov drift whose Allan-deviation peak equals the
    flat floor 0.664·B a datasheet's bias instability B stands for."""
    return FLICKER_FLOOR_FACTOR * b / gm_allan_peak_factor()


@dataclass(frozen=True)
class ChannelErrorSpec:
    """Frozen error parameters of n channels sampled every dt_s seconds (SI units)."""
    gain: np.ndarray            # (n, m) truth -> channels: scale · misalignment · mount
    bias: np.ndarray            # (n,) constant bias
    turn_on_sigma: np.ndarray   # (n,) σ of a bias drawn once per run
    noise_sigma: np.ndarray     # (n,) white noise σ per sample
    gm_sigma: np.ndarray        # (n,) stationary σ of the first-order Gauss-Markov drift
    gm_phi: np.ndarray          # (n,) exp(−dt/τ) of the drift (1 where no drift)
    rw_step_sigma: np.ndarray   # (n,) random-walk increment σ per sample (K·sqrt(dt))

    @property
    def n(self) -> int:
        return self.gain.shape[0]


def make_error_spec(
    n: int,
    dt_s: float,
    *,
    gain: np.ndarray | None = None,
    scale: float | np.ndarray = 0.0,
    bias: float | np.ndarray = 0.0,
    turn_on_sigma: float | np.ndarray = 0.0,
    noise_sigma: float | np.ndarray = 0.0,
    gm_sigma: float | np.ndarray = 0.0,
    gm_tau_s: float | np.ndarray = np.inf,
    rw_density: float | np.ndarray = 0.0,
) -> ChannelErrorSpec:
    """Build a `ChannelErrorSpec`. ``gain`` is the linear map before the scale factor
    (identity by default); ``scale`` is the fractional scale-factor error per channel;
    ``rw_density`` is the random-walk coefficient K (unit/√s), so the increment over one
    sample is K·√dt (IEEE Std 952-1997, rate random walk)."""
    def vec(v):
        return np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()

    base = np.eye(n) if gain is None else np.asarray(gain, dtype=float)
    tau = vec(gm_tau_s)
    phi = np.where(np.isfinite(tau) & (tau > 0), np.exp(-dt_s / np.where(tau > 0, tau, 1.0)), 1.0)
    gm = vec(gm_sigma)
    phi = np.where(gm > 0, phi, 1.0)
    arrays = dict(
        gain=(1.0 + vec(scale))[:, None] * base,
        bias=vec(bias),
        turn_on_sigma=vec(turn_on_sigma),
        noise_sigma=vec(noise_sigma),
        gm_sigma=gm,
        gm_phi=phi,
        rw_step_sigma=vec(rw_density) * np.sqrt(dt_s),
    )
    for a in arrays.values():
        a.flags.writeable = False  # the spec is frozen, its arrays too
    return ChannelErrorSpec(**arrays)


@dataclass
class ChannelErrorState:
    """Mutable side of the error model: drift states, fault offsets, pre-drawn block."""
    rng: np.random.Generator
    gm: np.ndarray               # (n,) Gauss-Markov drift after the last drawn sample
    walk: np.ndarray             # (n,) random walk after the last drawn sample
    offset: np.ndarray           # (n,) bias + turn-on bias (fixed for the run)
    fault_bias: np.ndarray       # (n,) added by a bias_step fault
    noise_scale: float           # multiplies the white noise (noise_scale fault)
    block_drift: np.ndarray      # (B, n) offset + GM + random walk of the coming samples
    block_noise: np.ndarray      # (B, n) white noise (σ applied) of the coming samples
    block_total: np.ndarray      # (B, n) drift + faults + scaled noise: what a sample adds
    cursor: np.ndarray           # (1,) int64: next unused row of the block; a device with a compiled
                                 # kernel points it into its data block (`bind_cursor`), so the kernel
                                 # and this state advance one cursor

    @property
    def row(self) -> int:
        return int(self.cursor[0])

    @row.setter
    def row(self, k: int) -> None:
        self.cursor[0] = k

    def bind_cursor(self, cursor: np.ndarray) -> None:
        """Keep the cursor in `cursor` (a (1,) int64 view, e.g. a field of a device's
        data block) from now on, carrying the current row over."""
        cursor[0] = self.cursor[0]
        self.cursor = cursor


def make_error_state(spec: ChannelErrorSpec, rng: np.random.Generator,
                     init_rng: np.random.Generator) -> ChannelErrorState:
    """Fresh state: turn-on bias and the initial drift drawn from ``init_rng`` (the drift
    starts in its stationary distribution, so statistics need no warm-up)."""
    n = spec.n
    z = init_rng.standard_normal(2 * n)
    empty = np.zeros((0, n))
    return ChannelErrorState(
        rng=rng,
        gm=spec.gm_sigma * z[n:],
        walk=np.zeros(n),
        offset=spec.bias + spec.turn_on_sigma * z[:n],
        fault_bias=np.zeros(n),
        noise_scale=1.0,
        block_drift=empty, block_noise=empty, block_total=empty,
        cursor=np.zeros(1, dtype=np.int64),
    )


def _refill(spec: ChannelErrorSpec, st: ChannelErrorState) -> None:
    n = spec.n
    w = st.rng.standard_normal((BLOCK_SAMPLES, 3 * n))
    # First-order Gauss-Markov, exact discretisation: x_k = φ x_(k−1) + σ sqrt(1−φ²) w_k
    # (Brown & Hwang 2012, eq. 4.2.16).
    drive = spec.gm_sigma * np.sqrt(1.0 - spec.gm_phi**2) * w[:, n:2 * n]
    gm = np.zeros((BLOCK_SAMPLES, n))
    for i in np.flatnonzero(spec.gm_sigma):
        gm[:, i], _ = lfilter([1.0], [1.0, -spec.gm_phi[i]], drive[:, i], zi=[spec.gm_phi[i] * st.gm[i]])
    st.gm = gm[-1].copy()
    # Random walk: b_k = b_(k−1) + K sqrt(dt) w_k.
    walk = st.walk + np.cumsum(spec.rw_step_sigma * w[:, 2 * n:], axis=0)
    st.walk = walk[-1].copy()
    st.block_drift = st.offset + gm + walk
    st.block_noise = w[:, :n] * spec.noise_sigma
    st.row = 0
    update_block(st)


def update_block(st: ChannelErrorState) -> None:
    """Recompute what the coming samples add, after a refill or a fault change."""
    st.block_total = st.block_drift + st.fault_bias + st.noise_scale * st.block_noise


def draw_errors(spec: ChannelErrorSpec, st: ChannelErrorState, n_samples: int) -> np.ndarray:
    """Additive errors (n_samples, n) of the next n_samples samples, exactly those
    `measure` would add one by one (for offline characterisation, e.g. Allan deviation)."""
    out = np.empty((n_samples, spec.n))
    done = 0
    while done < n_samples:
        if st.row >= st.block_total.shape[0]:
            _refill(spec, st)
        take = min(n_samples - done, st.block_total.shape[0] - st.row)
        out[done:done + take] = st.block_total[st.row:st.row + take]
        st.row += take
        done += take
    return out


def ensure_block(spec: ChannelErrorSpec, st: ChannelErrorState) -> None:
    """Draw the next block if the current one is used up (compiled tick loops read
    `block_total` rows themselves; drawing early gives the same numbers)."""
    if st.row >= st.block_total.shape[0]:
        _refill(spec, st)


@njit(cache=True)
def measure_into(gain, x, rand, row, y):
    """y = gain·x + rand[row]: the reported physical value of one sample (the product
    through BLAS, then the sample's row of pre-drawn errors, ``block_total``); returns
    the next row. The one implementation, for `measure` and the sample kernels."""
    np.dot(gain, x, y)
    for i in range(y.shape[0]):
        y[i] += rand[row, i]
    return row + 1


def measure(spec: ChannelErrorSpec, st: ChannelErrorState, x: np.ndarray) -> np.ndarray:
    """Reported physical value of the next sample for truth x: gain·x + errors."""
    ensure_block(spec, st)
    y = np.empty(spec.n)
    st.row = measure_into(spec.gain, np.ascontiguousarray(x, dtype=float), st.block_total, st.row, y)
    return y


@dataclass(frozen=True)
class CountField:
    """An integer signal on the wire: physical = raw · lsb, ``bits`` wide."""
    lsb: float
    bits: int
    signed: bool

    @cached_property
    def lo(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @cached_property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1


@njit(cache=True)
def quantise_into(y, lsb, lo, hi, out):
    """Counts of y into out[:len(y)]: nearest LSB, ties to even (as Python's round),
    clamped to [lo, hi]; True if any value was clamped. A NaN reads 0 and counts as
    clamped (a reading the device cannot represent). The one implementation, for
    `to_counts` and the sample kernels."""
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


def to_counts(y: np.ndarray, field: CountField) -> tuple[list[int], bool]:
    """Round to the nearest LSB (ties to even) and clamp to the field's range; the flag
    is True if any value was clamped (`quantise_into`)."""
    y = np.ascontiguousarray(y, dtype=float)
    out = np.empty(y.shape[0], dtype=np.int64)
    saturated = quantise_into(y, field.lsb, field.lo, field.hi, out)
    return out.tolist(), bool(saturated)
