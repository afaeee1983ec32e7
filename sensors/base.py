"""What every emulated sensor shares: timing, latency, availability, faults, streams.

A `Sensor` is stepped once per plant tick with that tick's `TruthSample`. It keeps a
short ring buffer of past truth so that a sample emitted at tick k describes tick
k − L (transport and processing latency, L ticks, stamped into ``epoch_mod``), emits only
on its own ticks (period and phase in ticks of the plant period), can lose samples
(dropout probability) or report them invalid (outage windows), and accepts an injected
faults (`sensors.faults`: the plan's types, several at once). What a sample contains
is the subclass's business (`Sensor._sample`, which calls the device's compiled
sample kernel over its model and data blocks, `sensors.kernels`). The frozen
part (`SensorTiming`, `Availability`, the device spec) never changes during a run; the
mutable part lives in `SensorState` and the error states, in the MjModel/MjData manner.
Random numbers come from streams named after the sensor, so adding or removing a sensor
never changes another's noise.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from plant.truth import TruthSample

from .errors import BLOCK_SAMPLES, update_block
from .faults import SENSOR_FAULTS, ArmedFault, apply_sensor_faults, checked_fault_params, fault_rng

Frame = tuple[str, dict[str, int]]

# the kinds `set_fault` takes: the plan's sensor fault types, and "dead" for "off"
FAULT_KINDS = (*SENSOR_FAULTS, "dead")


def stable_hash(text: str) -> int:
    """Process-independent hash of a name (CRC-32), for seeding per-name streams."""
    return zlib.crc32(text.encode("utf-8"))


def sensor_rng(run_seed: int, sensor_name: str, purpose: str) -> np.random.Generator:
    """Independent generator for one purpose (``"noise"``, ``"events"``, ...) of one sensor.

    SeedSequence(run_seed, spawn_key=(crc32(name), crc32(purpose))) depends only on the
    run seed and the two names, never on which other sensors exist.
    """
    ss = np.random.SeedSequence(run_seed, spawn_key=(stable_hash(sensor_name), stable_hash(purpose)))
    return np.random.Generator(np.random.PCG64(ss))


@dataclass(frozen=True)
class SensorTiming:
    """When a sensor samples, in plant ticks: every ``period_ticks`` ticks at
    ``(tick − phase_ticks) % period_ticks == 0``, describing the truth of ``latency_ticks``
    ticks earlier."""
    tick_us: int
    period_ticks: int
    phase_ticks: int = 0
    latency_ticks: int = 0

    @property
    def dt_s(self) -> float:
        """Time between two samples, s."""
        return self.period_ticks * self.tick_us * 1e-6

    @classmethod
    def from_rate(cls, tick_us: int, rate_hz: float, phase_ticks: int = 0, latency_ticks: int = 0) -> SensorTiming:
        period = 1e6 / (rate_hz * tick_us)
        period_ticks = int(round(period))
        if period_ticks < 1 or abs(period - period_ticks) > 1e-6 * period:
            raise ValueError(f"rate {rate_hz} Hz is not a whole number of {tick_us} us plant ticks")
        if latency_ticks < 0:
            raise ValueError("latency_ticks must be >= 0")
        return cls(tick_us=int(tick_us), period_ticks=period_ticks,
                   phase_ticks=int(phase_ticks) % period_ticks, latency_ticks=int(latency_ticks))


@dataclass(frozen=True)
class Availability:
    """Sample losses: each sample is lost with probability ``dropout_frac`` (it never
    leaves the device, but its seq is spent, so the receiver sees the gap); inside an
    outage window [start, end) of the measured instant's sim time the device sends
    frames marked invalid."""
    dropout_frac: float = 0.0
    outages_us: tuple[tuple[int, int], ...] = ()

    @classmethod
    def from_params(cls, dropout_frac: float = 0.0, outages_s: Any = ()) -> Availability:
        return cls(dropout_frac=float(dropout_frac),
                   outages_us=tuple((int(round(a * 1e6)), int(round(b * 1e6))) for a, b in outages_s))

    def in_outage(self, t_us: int) -> bool:
        return any(a <= t_us < b for a, b in self.outages_us)


@dataclass
class SensorState:
    """Mutable bookkeeping common to all sensors."""
    history: list                       # ring buffer of the last latency_ticks + 1 TruthSamples
    events_rng: np.random.Generator     # dropout draws
    dropout_u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dropout_row: int = 0
    seq: int = 0                        # rolling 4-bit counter of the next sample
    fault_kind: str | None = None       # the last fault armed (None: healthy)
    fault_reported: bool = False        # whether the device sets its fault bit
    last_frames: list | None = None     # last emitted frames (for the stuck fault)
    faults: list = field(default_factory=list)   # armed faults (sensors.faults.ArmedFault), in arming order


class Sensor:
    """Base of the emulated devices. Subclasses set ``device_class`` and implement
    `_sample` and `_error_states`; construction takes a frozen device spec (which has
    ``name``, ``timing``, ``availability``) and the run seed."""

    device_class: ClassVar[str] = ""
    # error-state name (`_error_states`) -> the data-block field holding its cursor
    cursor_fields: ClassVar[dict[str, str]] = {}

    def __init__(self, spec: Any, run_seed: int):
        self.spec = spec
        self.run_seed = int(run_seed)
        self.state = SensorState(
            history=[None] * (spec.timing.latency_ticks + 1),
            events_rng=sensor_rng(run_seed, spec.name, "events"),
        )

    @property
    def name(self) -> str:
        return self.spec.name

    def rng(self, purpose: str) -> np.random.Generator:
        return sensor_rng(self.run_seed, self.spec.name, purpose)

    # -- per tick ---------------------------------------------------------------------
    def step(self, truth: TruthSample) -> list[Frame]:
        """Advance one plant tick; return the frames this device emits at this tick."""
        frames = self._emit(truth)
        faults = self.state.faults
        if faults:
            frames = apply_sensor_faults(self.device_class, faults, truth.tick, frames, self.spec.timing.tick_us)
        return frames

    def _emit(self, truth: TruthSample) -> list[Frame]:
        st = self.state
        timing = self.spec.timing
        hist = st.history
        hist[truth.tick % len(hist)] = truth
        if (truth.tick - timing.phase_ticks) % timing.period_ticks:
            return []
        measured_tick = truth.tick - timing.latency_ticks
        sample = hist[measured_tick % len(hist)]
        if sample is None or sample.tick != measured_tick:
            return []  # not yet `latency_ticks` of history (start of run)
        seq = st.seq
        st.seq = (seq + 1) & 0xF
        availability = self.spec.availability
        dropped = availability.dropout_frac > 0.0 and self._next_dropout_u() < availability.dropout_frac
        available = not (availability.outages_us and availability.in_outage(sample.t_us))
        trailer = {"epoch_mod": measured_tick & 0xFF, "seq": seq, "fault": 1 if st.fault_reported else 0}
        # The sample is always computed so that every sample consumes its random draws.
        frames = self._sample(sample, available, trailer)
        if dropped:
            return []
        st.last_frames = frames   # what a stuck fault armed later freezes
        return frames

    def _next_dropout_u(self) -> float:
        st = self.state
        if st.dropout_row >= st.dropout_u.shape[0]:
            st.dropout_u = st.events_rng.random(BLOCK_SAMPLES)
            st.dropout_row = 0
        u = st.dropout_u[st.dropout_row]
        st.dropout_row += 1
        return float(u)

    # -- faults -----------------------------------------------------------------------
    def add_fault(self, index: int, kind: str, params: dict | None = None) -> ArmedFault:
        """Arm fault `index` of a plan: a type of `sensors.faults.SENSOR_FAULTS` with its
        checked parameters (``report`` sets the device's fault bit). Faults add up: a
        bias step and an intermittent fault may be armed together."""
        if kind == "dead":
            kind = "off"
        params = checked_fault_params(self.name, kind, params, SENSOR_FAULTS)
        errors = self._error_states()
        if kind == "bias_step":
            channels = params.get("channels") or next(iter(errors))
            if channels not in errors:
                raise ValueError(f"{self.name}: bias_step channels {channels!r} unknown; known: {sorted(errors)}")
            shape = errors[channels].fault_bias.shape
            bias = np.asarray(params["bias"], dtype=float)
            if bias.size not in (1, shape[0]):
                raise ValueError(f"{self.name}: bias_step bias has {bias.size} values, channel set {channels!r} "
                                 f"has {shape[0]}: give one value or {shape[0]}")
            params["channels"] = channels
        elif kind == "noise_scale":
            params["k"] = float(params["k"])
        fault = ArmedFault(int(index), kind, params, rng=fault_rng(self.run_seed, self.name, int(index)))
        if kind == "stuck" and self.state.last_frames is not None:
            fault.held = {msg: dict(sig) for msg, sig in self.state.last_frames}
        self.state.faults.append(fault)
        self._refresh_faults()
        return fault

    def remove_fault(self, index: int) -> ArmedFault | None:
        """Disarm fault `index` (None if it is not armed). Frames a delayed fault still
        holds are lost, as a device reset loses its queue."""
        st = self.state
        for k, f in enumerate(st.faults):
            if f.index == index:
                del st.faults[k]
                self._refresh_faults()
                return f
        return None

    def _refresh_faults(self) -> None:
        """The error states and flags from the faults armed now."""
        st = self.state
        st.fault_kind = st.faults[-1].kind if st.faults else None
        st.fault_reported = any(f.params.get("report", False) for f in st.faults)
        for name, err in self._error_states().items():
            bias = np.zeros_like(err.fault_bias)
            k = 1.0
            for f in st.faults:
                if f.kind == "bias_step" and f.params["channels"] == name:
                    bias = bias + np.broadcast_to(np.asarray(f.params["bias"], dtype=float), bias.shape)
                elif f.kind == "noise_scale":
                    k *= f.params["k"]
            err.fault_bias = bias
            err.noise_scale = k
            update_block(err)

    def set_fault(self, kind: str, *, report: bool = False, **params: Any) -> None:
        """Inject one fault, replacing any other: ``stuck`` (data frozen at the last
        emitted value), ``bias_step`` (``bias=`` array added to a channel set,
        ``channels=`` which set, default the first), ``noise_scale`` (``k=`` multiplies
        the white noise), ``dead`` or ``off`` (no output), or any other type of
        `sensors.faults.SENSOR_FAULTS`. ``report=True`` makes the device set its fault bit."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {kind!r}; expected one of {FAULT_KINDS}")
        self.clear_fault()
        self.add_fault(-1, kind, {**params, "report": bool(report)})

    def clear_fault(self) -> None:
        """Remove every injected fault. The device goes on with its own random stream,
        exactly as if the fault had never happened (faults consume no draws of it)."""
        self.state.faults.clear()
        self._refresh_faults()

    def __setstate__(self, state: dict) -> None:
        # a copy (pickle, deepcopy) gets its arrays back as separate buffers: the views a
        # device keeps into its own blocks must point into the copy's blocks again
        self.__dict__.update(state)
        self._bind_blocks()

    # -- subclass hooks ---------------------------------------------------------------
    def _bind_blocks(self) -> None:
        """Point the error states' cursors (`cursor_fields`) into this device's data
        block and its flat counts view onto its counts block (devices with a compiled
        kernel, which keep ``data`` and ``out``; called at construction and on a copy)."""
        if not self.cursor_fields:
            return
        errors = self._error_states()
        for name, field_name in self.cursor_fields.items():
            errors[name].bind_cursor(self.data[field_name])
        self.out_counts = self.out.view(np.int64)   # the same memory, flat: one tolist() per sample

    def _sample(self, truth: TruthSample, available: bool, trailer: dict[str, int]) -> list[Frame]:
        """Frames of one sample describing ``truth``. ``available`` is False inside an
        outage window; ``trailer`` holds the epoch_mod, seq and fault values of this
        sample, for the frames whose messages carry them."""
        raise NotImplementedError

    def _error_states(self) -> dict:
        """Named error states of the device (the first is the default for bias_step)."""
        raise NotImplementedError


COMMON_PARAMS = ("rate_hz", "phase_ticks", "latency_ticks", "dropout_frac", "outages_s")


def common_from_params(params: dict, tick_us: int) -> tuple[SensorTiming, Availability]:
    """Timing and availability from a device's parameter dict (keys `COMMON_PARAMS`)."""
    timing = SensorTiming.from_rate(tick_us, float(params["rate_hz"]), int(params.get("phase_ticks", 0)),
                                    int(params.get("latency_ticks", 0)))
    availability = Availability.from_params(params.get("dropout_frac", 0.0), params.get("outages_s", ()))
    return timing, availability


def check_params(device_class: str, params: dict, known: tuple[str, ...]) -> None:
    """Refuse parameters a device does not know (a misspelt key would silently do nothing)."""
    unknown = set(params) - set(known) - set(COMMON_PARAMS)
    if unknown:
        raise ValueError(f"{device_class}: unknown parameters {sorted(unknown)}")
