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
# the body's angular momentum budget over MOMENTUM_WINDOW_S: I Δω (gyro) + Δh (wheels,
# tachometers) against the torques the flight software knows of (gyroscopic ω × H,
# the magnetorquers' m × B); what is left over is the environment's torques (< 1e-6 N m
# s over the window in LEO), the gyro's noise (ARW 5e-5 rad/√s: ~1e-5 N m s of I Δω)
# and the sample-time skew between gyro and tachometers (a tick at 1 mN m: 1e-4 N m s).
# A residual beyond MOMENTUM_FLOOR_NMS and MOMENTUM_RATIO of the exchange itself, for
# MOMENTUM_WINDOWS windows running, is a gyro or a tachometer lying: the gyro when the
# tachometers show the impulse commanded, else the tachometers
MOMENTUM_WINDOW_S = 2.0
MOMENTUM_FLOOR_NMS = 2.0e-4
MOMENTUM_RATIO = 0.5
MOMENTUM_WINDOWS = 2
# the coarse Sun sensors' summed photocurrents (in full-Sun counts at normal incidence)
# against the illumination expected while the onboard model has the Sun in view: a
# set of cosine-law cells sums to between the geometry's least and greatest
# (1 and √3 for the six faces of a cube), plus the Earth's albedo (< 0.4 of the Sun),
# times CSS_SUM_MARGIN for the Sun's distance and the cells' scale; the fine Sun
# sensor's direction a unit vector (within FSS_NORM_TOL) and within FSS_CSS_MAX_RAD of
# the coarse one (whose albedo error reaches ~20 deg). SUN_SAMPLES running isolate
CSS_ALBEDO_MAX = 0.4
CSS_SUM_MARGIN = 1.25
FSS_NORM_TOL = 1.0e-6
FSS_CSS_MAX_RAD = math.radians(30.0)
SUN_SAMPLES = 10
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
        self._momentum = None   # window: [start t, I ω0, h0, known impulse, commanded Δh]
        self._momentum_bad = 0
        self.momentum_residual_Nms = math.nan   # |residual| of the last window (telemetry)
        self._sun_t = -math.inf
        self._sun_bad: dict[str, int] = {}
        self.css_sum = math.nan                 # the last coarse sum checked, full-Sun units
        self.fss_css_angle_rad = math.nan       # the last fine / coarse Sun disagreement
        self._css_geometry = None               # (least, greatest) sum of the cells' geometry
        self._fss_norm = 1.0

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
        # isolated sensors are checked too (unused): how they show they are sound again
        suspect |= self._momentum_check(t_s, drivers, control)
        suspect |= self._sun_check(t_s, drivers, estimation)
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

    def _momentum_check(self, t_s: float, drivers, control) -> set[str]:
        """The body's momentum budget over a window: gyro and tachometers against each
        other (MOMENTUM_*). Returns the keys it suspects."""
        gyro, tach = drivers.samples.get("gyro"), drivers.samples.get("tach")
        if gyro is None or tach is None or not (gyro.valid and tach.valid) or control.thrust_on \
                or self.model.n_wheels == 0:
            self._momentum = None   # a thruster's torque is not in the budget: start again after
            return set()
        m = self.model
        dt = drivers.tick_us * 1e-6
        w = gyro.value
        h_w = m.wheel_axes.T @ (tach.value * m.cfg.wheel_rotor_inertia_kgm2)
        if self._momentum is None:
            self._momentum = [t_s, m.inertia @ w, h_w, np.zeros(3), np.zeros(3)]
            return set()
        win = self._momentum
        known = -mu.cross3(w, m.inertia @ w + h_w)
        mag = drivers.samples.get("mag")
        if mag is not None and mag.valid and "mag" not in self.isolated:
            known = known + mu.cross3(control.dipole_cmd, mag.value)
        elif np.any(control.dipole_cmd):
            self._momentum = None   # the rods' torque is unknown without the field
            return set()
        win[3] += known * dt
        win[4] += m.wheel_axes.T @ control.wheel_torque_cmd * dt
        if t_s - win[0] < MOMENTUM_WINDOW_S - 1e-9:
            return set()
        d_iw, d_h = m.inertia @ w - win[1], h_w - win[2]
        r = d_iw + d_h - win[3]
        res = mu.norm3(r)
        self.momentum_residual_Nms = res
        self._momentum = [t_s, m.inertia @ w, h_w, np.zeros(3), np.zeros(3)]
        if res <= max(MOMENTUM_FLOOR_NMS, MOMENTUM_RATIO * (mu.norm3(d_iw) + mu.norm3(d_h))):
            self._momentum_bad = 0
            return set()
        self._momentum_bad += 1
        # the tachometers show the wheels taking the impulse commanded: the gyro lies
        key = "gyro" if mu.norm3(d_h - win[4]) <= 0.5 * res else "tach"
        if self._momentum_bad >= MOMENTUM_WINDOWS:
            self.isolate(key, t_s, f"momentum off {res:.2g} Nms")
        return {key}

    def _css_bounds(self) -> tuple[float, float]:
        """Least and greatest summed cosine response of the cells over Sun directions."""
        if self._css_geometry is None:
            n = self.model.css_normals
            k = np.arange(2000) + 0.5   # a Fibonacci sphere of directions
            z = 1.0 - 2.0 * k / 2000.0
            phi = math.pi * (1.0 + 5.0 ** 0.5) * k
            d = np.stack([np.sqrt(1.0 - z * z) * np.cos(phi), np.sqrt(1.0 - z * z) * np.sin(phi), z], axis=1)
            sums = np.maximum(d @ n.T, 0.0).sum(axis=1)
            self._css_geometry = (float(sums.min()), float(sums.max()))
        return self._css_geometry

    def _sun_check(self, t_s: float, drivers, estimation) -> set[str]:
        """Sun sensors' plausibility: the coarse cells' summed light against the Sun
        expected in view, the fine sensor's unit norm and its agreement with the coarse
        direction (CSS_*, FSS_*, SUN_SAMPLES). Returns the keys it suspects."""
        css, fss = drivers.samples.get("css"), drivers.samples.get("fss")
        latest = max(s.t_s for s in (css, fss) if s is not None) if (css or fss) else None
        if latest is None or latest <= self._sun_t:
            return set()   # nothing new
        self._sun_t = latest
        bad: set[str] = set()
        css_ok = css is not None and css.valid
        total = getattr(drivers, "css_sum", math.nan)
        if css_ok and math.isfinite(total) and estimation.ekf is not None and drivers.epoch_jd_utc is not None:
            sun, _ = estimation.references(t_s, drivers)
            if sun is not None:
                _, hi = self._css_bounds()
                self.css_sum = total
                if total > CSS_SUM_MARGIN * hi + CSS_ALBEDO_MAX:
                    bad.add("css")
        if fss is not None and fss.valid:
            norm = mu.norm3(fss.value)
            self._fss_norm = norm
            if not abs(norm - 1.0) <= FSS_NORM_TOL:
                bad.add("fss")
            elif css_ok and "css" not in bad and "css" not in self.isolated:
                self.fss_css_angle_rad = math.acos(min(1.0, max(-1.0, float(fss.value @ css.value))))
                if self.fss_css_angle_rad > FSS_CSS_MAX_RAD:
                    bad.add("fss")
        for key in ("css", "fss"):
            if key in bad:
                n = self._sun_bad[key] = self._sun_bad.get(key, 0) + 1
                if n >= SUN_SAMPLES:
                    if key == "css":
                        why = f"sum {self.css_sum:.2f} Suns > {CSS_SUM_MARGIN * self._css_bounds()[1] + CSS_ALBEDO_MAX:.2f}"
                    elif not abs(self._fss_norm - 1.0) <= FSS_NORM_TOL:
                        why = f"|v| {self._fss_norm:.6f}, not a unit"
                    else:
                        why = f"{math.degrees(self.fss_css_angle_rad):.0f} deg from CSS"
                    self.isolate(key, t_s, why)
            else:
                self._sun_bad[key] = 0
        return bad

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
