"""The FDIR stage: stale, implausible or inconsistent data detected and isolated; the answer to a lasting fault.

Owns what the flight software believes about the health of its sensors and wheels.
Each cycle, after the orbit estimate and before the attitude estimate, it checks the
fresh samples: frozen data (a vector sensor whose every channel repeats the same
counts for FROZEN_SAMPLES samples running while the gyro says the direction it
measures turned: a real one's noise, or the turn, would have moved it), the magnetometer's
magnitude against the onboard WMM at the estimated position, and each wheel's response
to its own command (the momentum its tachometer shows against the torque commanded
over a second). The orbit filter gates each GPS fix on its innovation (`gate`); a
sensor failing its gate GATE_SAMPLES times running is isolated too. An isolated
sensor is invisible to the other stages (the drivers' `fresh` does not
offer it), so estimation goes on degraded: gyro propagation and the remaining vector,
orbit prediction without GPS. It is readmitted after READMIT_S of passing every check.
A failed wheel is flown around when the remaining wheels still span three axes (the
control allocation without it, `FswModel(failed_wheels=...)`), else the spacecraft goes
safe on the magnetorquers and stays there; any isolation lasting SAFE_AFTER_S sends it
safe as well. Every decision is an event (a STATUSTEXT, so each text fits its 50
characters) and a telemetry column.

The checks are bounds a clean run never reaches (tests/integration/test_fdir_run.py
runs the quick-start and finds no detection), so a healthy spacecraft flies exactly
as it would without this stage.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_sim import mathutil as mu
from firmware_sim.stages.modes import STALE_BIT

# samples running with every channel unchanged: frozen (at 10 Hz, one second; with a
# noise of a few LSB per channel the chance of a healthy repeat of all three is < 1e-3
# per sample, of ten in a row nil)
FROZEN_SAMPLES = 10
# ... while the gyro says the measured direction turned by FROZEN_TURN_RAD
FROZEN_TURN_RAD = math.radians(2.0)
FROZEN_KEYS = ("mag", "css", "fss")
# |b| measured over |b| of the onboard WMM: outside this band the field is not the
# Earth's here (WMM's own error is < 1 % of the field; a soft-iron or bias fault is not)
MAG_RATIO_BAND = (0.8, 1.25)
# an innovation beyond GATE_SIGMAS standard deviations (and beyond the floor, which
# covers the reference models' own errors) is refused; GATE_SAMPLES refused running
# isolate the sensor
GATE_SIGMAS = 6.0
GATE_FLOOR_RAD = math.radians(20.0)
GATE_FLOOR_M = 1000.0
GATE_SAMPLES = 10
# a wheel that shows less than WHEEL_RESPONSE_MIN of the momentum commanded over a
# WHEEL_WINDOW_S window (while at least WHEEL_MIN_IMPULSE_NMS was commanded), for
# WHEEL_WINDOWS windows running, has failed, once some window showed a wheel answering
WHEEL_WINDOW_S = 1.0
WHEEL_RESPONSE_MIN = 0.25
WHEEL_MIN_IMPULSE_NMS = 1.0e-5   # 1 % of a 1 mN m wheel for a second: ~50 LSB of its tachometer
WHEEL_WINDOWS = 2
WHEEL_RESPONDS = 0.5   # a window showing this much of its impulse: the tachometers see the wheels answer
READMIT_S = 30.0     # a sensor passing every check this long is trusted again
SAFE_AFTER_S = 60.0  # an attitude sensor isolated this long: safe mode
ATTITUDE_KEYS = ("mag", "gyro")


class Fdir:
    """Sensor and wheel health of one flight computer: suspicions, isolations, failures."""

    def __init__(self, ledger):
        self.ledger = ledger
        self.model = None   # the model block in force, set by the cycle
        # key -> (time isolated, why); shared with the drivers, whose `fresh` hides them
        self.isolated: dict[str, tuple[float, str]] = {}
        self.failed_wheels: tuple[int, ...] = ()
        self.safe_hold: str | None = None   # why FDIR keeps the spacecraft safe (None: it does not)
        self.detections = 0
        self.gate_refused = 0
        self.last_refused_t = -math.inf
        self.last_suspect_t: dict[str, float] = {}
        self._gated: dict[str, tuple[float, bool]] = {}   # key -> (sample time, verdict)
        self._last: dict[str, tuple[float, np.ndarray]] = {}
        self._repeats: dict[str, int] = {}
        self._turn: dict[str, float] = {}
        self._gate_run: dict[str, int] = {}
        self._wheel = None   # (window start t, tach at start, commanded impulse so far) per window
        self._wheel_bad: dict[int, int] = {}
        self.wheels_seen_responding = False

    # ------------------------------------------------------------------ decisions

    def isolate(self, key: str, t_s: float, why: str) -> None:
        if key in self.isolated:
            return
        self.isolated[key] = (t_s, why)
        self.detections += 1
        self.ledger.counters["fdir_isolations"] += 1
        self.ledger.event(t_s, f"FDIR {key} isolated: {why}")

    def _readmit(self, key: str, t_s: float) -> None:
        del self.isolated[key]
        self.ledger.event(t_s, f"FDIR {key} readmitted")

    def troubled(self, t_s: float, timeout_s: float) -> bool:
        """Something is isolated, or a measurement was refused within timeout_s (a fast
        path that does not gate its input must not run)."""
        return bool(self.isolated) or t_s - self.last_refused_t < timeout_s

    def isolated_mask(self) -> int:
        """FSW_HEALTH's stale bits of the isolated sensors."""
        return sum(1 << STALE_BIT[k] for k in self.isolated if k in STALE_BIT)

    def failed_wheel_mask(self) -> int:
        return sum(1 << k for k in self.failed_wheels)

    # ------------------------------------------------------------------ the gate

    def gate(self, key: str, t_s: float, sample_t_s: float, miss: float, sigma: float, floor: float) -> bool:
        """True if an innovation of size `miss` (sigma: its standard deviation) of the
        sample taken at `sample_t_s` is accepted; a refusal is counted and GATE_SAMPLES
        running isolate `key`. An isolated sensor is still gated (without being used),
        which is how it shows it is sound again. One verdict per sample."""
        seen = self._gated.get(key)
        if seen is not None and seen[0] == sample_t_s:
            return seen[1]
        ok = miss <= max(GATE_SIGMAS * sigma, floor)
        self._gated[key] = (sample_t_s, ok)
        if ok:
            self._gate_run[key] = 0
            return True
        self.gate_refused += 1
        self.last_refused_t = t_s
        self.ledger.counters["fdir_gate_refused"] += 1
        n = self._gate_run[key] = self._gate_run.get(key, 0) + 1
        if n >= GATE_SAMPLES:
            self.isolate(key, t_s, f"innovation {miss:.3g} > gate {max(GATE_SIGMAS * sigma, floor):.3g}")
        return False

    # ------------------------------------------------------------------ the stage

    def check(self, t_s: float, drivers, estimation, control) -> bool:
        """The checks of one cycle. Returns True when the wheels failed changed (the
        cycle then installs the control allocation without them)."""
        samples = drivers.samples
        suspect: set[str] = set()
        gyro = drivers.fresh("gyro", t_s, max_age_s=1.0)
        for key in FROZEN_KEYS:
            s = samples.get(key)
            if s is None or not s.valid:
                continue
            last = self._last.get(key)
            if last is not None and s.t_s <= last[0]:
                continue   # nothing new
            if last is not None and np.array_equal(s.value, last[1]):
                n = self._repeats[key] = self._repeats.get(key, 0) + 1
                # the angle the direction should have turned meanwhile (|ω × v̂| dt):
                # a noiseless sensor on a still spacecraft repeats itself and is sound
                if gyro is not None:
                    v = s.value / max(mu.norm3(s.value), 1e-300)
                    self._turn[key] = self._turn.get(key, 0.0) + mu.norm3(mu.cross3(gyro.value, v)) \
                        * (s.t_s - last[0])
            else:
                n = self._repeats[key] = 0
                self._turn[key] = 0.0
            self._last[key] = (s.t_s, s.value)
            if n + 1 >= FROZEN_SAMPLES and self._turn.get(key, 0.0) >= FROZEN_TURN_RAD:
                suspect.add(key)
                self.isolate(key, t_s, f"frozen x{n + 1}, {math.degrees(self._turn[key]):.1f} deg turn")
        mag = samples.get("mag")
        if mag is not None and mag.valid and estimation.ekf is not None and drivers.epoch_jd_utc is not None:
            _, b_ref = estimation.references(t_s, drivers)
            if b_ref is not None:
                ratio = mu.norm3(mag.value) / mu.norm3(b_ref)
                if not MAG_RATIO_BAND[0] <= ratio <= MAG_RATIO_BAND[1]:
                    suspect.add("mag")
                    self.isolate("mag", t_s, f"|B| {ratio:.2f} x WMM")
        for key, run in self._gate_run.items():
            if run:
                suspect.add(key)
        for key in list(self.isolated):
            if key in suspect:
                self.last_suspect_t[key] = t_s
            elif t_s - self.last_suspect_t.setdefault(key, t_s) >= READMIT_S and self._fresh_seen(key, samples):
                self._readmit(key, t_s)
        changed = self._wheels(t_s, drivers, control)
        self._decide(t_s)
        return changed

    def _fresh_seen(self, key: str, samples) -> bool:
        s = samples.get(key)
        return s is not None and s.valid

    def _wheels(self, t_s: float, drivers, control) -> bool:
        """Each wheel's momentum change over a window against the impulse commanded."""
        c = self.model.cfg
        tach = drivers.samples.get("tach")
        if tach is None or not tach.valid or "tach" in self.isolated:
            self._wheel = None
            return False
        dt = drivers.tick_us * 1e-6
        h = tach.value * c.wheel_rotor_inertia_kgm2
        if self._wheel is None:
            self._wheel = [t_s, h.copy(), np.zeros(len(h))]
            return False
        start, h0, impulse = self._wheel
        impulse += control.wheel_torque_cmd * dt
        if t_s - start < WHEEL_WINDOW_S - 1e-9:
            return False
        changed = False
        dh = h - h0
        for k in range(len(h)):
            if k in self.failed_wheels:
                continue
            if abs(impulse[k]) >= WHEEL_MIN_IMPULSE_NMS \
                    and dh[k] * math.copysign(1.0, impulse[k]) >= WHEEL_RESPONDS * abs(impulse[k]):
                self.wheels_seen_responding = True
            # only tachometers that have shown a wheel answering its command are evidence
            # (a plant that does not turn its wheels, the orbit fidelity, never does)
            if self.wheels_seen_responding and abs(impulse[k]) >= WHEEL_MIN_IMPULSE_NMS \
                    and dh[k] * math.copysign(1.0, impulse[k]) < WHEEL_RESPONSE_MIN * abs(impulse[k]):
                n = self._wheel_bad[k] = self._wheel_bad.get(k, 0) + 1
                if n >= WHEEL_WINDOWS:
                    self.failed_wheels = tuple(sorted((*self.failed_wheels, k)))
                    self.detections += 1
                    self.ledger.counters["fdir_wheels_failed"] += 1
                    self.ledger.event(t_s, f"FDIR wheel {k} failed: {dh[k]:.2g} of {impulse[k]:.2g} Nms")
                    changed = True
            else:
                self._wheel_bad[k] = 0
        self._wheel = [t_s, h.copy(), np.zeros(len(h))]
        return changed

    def wheels_span(self) -> bool:
        """The wheels not failed still span the three body axes."""
        axes = np.asarray(self.model.cfg.wheel_axes_body, float)
        keep = [k for k in range(len(axes)) if k not in self.failed_wheels]
        return len(keep) >= 3 and np.linalg.matrix_rank(axes[keep]) == 3

    def _decide(self, t_s: float) -> None:
        """Whether FDIR holds the spacecraft safe: wheels that no longer span three
        axes, or an attitude sensor isolated for SAFE_AFTER_S."""
        why = None
        if self.failed_wheels and not self.wheels_span():
            why = f"wheels {list(self.failed_wheels)} failed, rest span < 3 axes"
        for key in ATTITUDE_KEYS:
            since = self.isolated.get(key)
            if since is not None and t_s - since[0] >= SAFE_AFTER_S:
                why = why or f"{key} isolated for {t_s - since[0]:.0f} s"
        if why is not None and self.safe_hold is None:
            self.ledger.event(t_s, f"FDIR safe: {why}")
        elif why is None and self.safe_hold is not None:
            self.ledger.event(t_s, "FDIR safe hold released")
        self.safe_hold = why
