"""Express ticks: the `direct` run of an orbit-only mission as one compiled loop.

Owns the fast path of long mission studies (seed thesis 000's 57.83-day Phase II is
5·10⁷ ticks of 0.1 s). In `direct` mode, `orbit` fidelity, with a GPS receiver as the
only sensor and a flight software whose attitude is held by an external unit
(`fsw.adcs = "external"`: orbit EKF and energy controller only), a tick is: GPS
sample → flight-software cycle → thrust command → thruster → orbit step. The Python
path runs it at ~1 ms a tick; here the quiet ticks run inside one numba loop that
calls the *same* compiled kernels the Python path calls, each owned by its layer
(plant: `tick.orbit_run`, `tick.truth_fill`, `tick.thrust_tick_kernel` (thrusters,
their wrench and ΔV), `tick.mass_update_kernel`; sensor: `gps.gps_sample_kernel`, after
`errors.measure`'s sum with a unit gain; flight software: `ekf.predict_kernel`,
`ekf.update_kernel`, `core.gps_fix_eci`, `energy.energy_thrust_kernel`,
`stages.drivers.sample_time_s_kernel`; codec: `can_codec.quantise_kernel`), and the
run's end conditions through the predicates of `bench.run.stops`, with the same scalar
arithmetic in the same order, so its results are bit-identical to the Python path
(tests/integration/test_express.py compares both, and a shortened `hil` run, column by column).

Only quiet ticks run here; a tick that needs anything else goes through the normal
Python path of `bench.run.runner`: the ticks that log a row, the first tick of each 10 s
period (BENCH_CONFIG / BENCH_EPOCH frames and the onboard reference window), a tick
that needs fresh random numbers (a GPS error block or a thrust-noise block used up),
a new UTC day, and the plant's cache refreshes (served between ticks, as
`Plant.step` serves them). The loop stops on the run's plant conditions (re-entry
altitude, propellant exhausted, target energy: `stops.plant_stop_code`) exactly where
the Python loop would. It reaches the plant through its public views
(`Plant.state_views`, `truth_width`, `serve`, `thrusters_changed`).

No library does this: it is the bench's own lockstep loop, compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from firmware_sim.config import MODES
from firmware_sim.core import FlightSoftware, Sample, gps_fix_eci
from firmware_sim.manoeuvre import G0_MPS2 as FSW_G0_MPS2
from firmware_sim.orbit.ekf import GpsUpdate, predict_kernel, update_kernel
from firmware_sim.orbit.energy import energy_thrust_kernel
from firmware_sim.stages.drivers import sample_time_s_kernel
from plant import forces
from plant.constants import G0_MPS2
from plant.tick import mass_update_kernel, thrust_tick_kernel
from protocols.can_codec import quantise_kernel
from sensors.errors import ensure_block
from sensors.gps import GpsReceiver, gps_sample_kernel, utc_day_key

from bench.run.stops import NO_STOP, PlantStops, plant_stop_code

# stop codes of the loop; STOP_PLANT: one of the run's plant conditions fired (bench.run.stops,
# its code in ExpressTicks.plant_code)
DONE, STOP_REFILL, STOP_FLAGS, STOP_PLANT = 0, 1, 2, 3
CONFIG_PERIOD_US = 10_000_000   # protocols.lockstep: BENCH_CONFIG every 10 s; reference window 10 s

# flight-software scalars (array F)
(F_T_S, F_PROP_USED, F_THRUST_CMD, F_THRUST_ON, F_ENERGY_ERR, F_WANTS, F_NEXT_THRUST_US, F_GPS_USED_T,
 F_GPS_T, F_GPS_VALID, F_GPS_PRESENT, F_LAST_VALID_GPS, F_EKF_T, F_NIS, F_STALE, F_DEGRADED, F_DELTA_V,
 N_F) = range(18)
# counters (array C)
(C_FRAMES, C_INVALID, C_FIXES, C_UPDATES, C_CYCLES, C_STALE, C_COMPLETE, C_TICKS, C_GPS_ROW, C_GPS_SEQ,
 C_FLAGS, C_GPS_WEEK, C_GPS_TOW, C_GPS_FIX, C_GPS_EPOCH, C_GPS_SEQ_LAST, C_PLANT_STOP, N_C) = range(18)
# constants (array K)
(K_TICK_US, K_DT, K_MASS_CFG, K_ISP, K_FSW_G0, K_Q, K_CDA, K_MASS_NOM, K_ET, K_GAIN, K_NORMALISED, K_TMIN,
 K_TMAX, K_OFF_SURPLUS, K_TIMEOUT, K_EQEQ, K_GPS_PERIOD, K_GPS_PHASE, K_TTFF_US,
 K_POS_FACTOR, K_POS_OFFSET, K_VEL_FACTOR, K_VEL_OFFSET, K_THR_FACTOR, K_THR_OFFSET, K_THR_LO, K_THR_HI,
 K_DAT, K_DAT_DAY, K_DRY_MASS, K_THRUSTER_ID, K_PLANT_G0,
 K_WIN, K_WIN_KEY, K_DIR, N_K) = range(36)


@njit(cache=True)
def express_loop(tick0, n_max, P, wmm, qpos, qvel, dipole_cmd, tbuf, th_table, th_dir, th_pos, held_prop,
                 tank_share, on, command_N, propellant_kg, thrust_N, impulse_Ns, noise_u, noise_row,
                 gps_block, gps_value, ekf_x, ekf_P, ekf_R, ekf_p, c_gcrf_tod, nu_out, S_out, F, C, K, limits):
    """Up to n_max quiet ticks from tick0; returns (ticks done, stop code)."""
    tick_us = int(K[K_TICK_US])
    dt = K[K_DT]
    nw = int(P[forces.N_WHEELS])
    o = 22 + 2 * nw
    n_thr = th_table.shape[0]
    counts = np.zeros(6)
    pv = np.zeros(6)
    for n in range(n_max):
        tick = tick0 + n
        t_us = int(P[forces.T_US])
        # ---- what the Python tick would need from outside: leave it to the Python path
        if math.floor((t_us * 1e-6) / K[K_WIN]) != K[K_WIN_KEY]:
            return n, STOP_REFILL               # a new reference window (FlightSoftware.slow_terms)
        gps_due = (tick - int(K[K_GPS_PHASE])) % int(K[K_GPS_PERIOD]) == 0
        if gps_due and C[C_GPS_ROW] >= gps_block.shape[0]:
            return n, STOP_REFILL
        for i in range(n_thr):
            if th_table[i, 2] > 0 and noise_row[i] >= noise_u.shape[1]:
                return n, STOP_REFILL
        # ---- plant truth and the GPS receiver (sensors.gps.GpsReceiver: measure, gps_sample_kernel)
        if gps_due:
            res = forces.truth_fill(P, qpos, qvel, tbuf)
            jd_utc = res[1]
            if math.floor(jd_utc - 0.5) != K[K_DAT_DAY]:
                return n, STOP_REFILL            # a new UTC day: its TAI - UTC from the Python path
            row = C[C_GPS_ROW]
            C[C_GPS_ROW] = row + 1
            for i in range(6):   # sensors.errors.measure with a unit gain (eligible)
                pv[i] = tbuf[o + i] + gps_block[row, i]
            week, tow_ms, fix = gps_sample_kernel(jd_utc, K[K_DAT], t_us, K[K_TTFF_US], True, pv, counts)
            seq = C[C_GPS_SEQ]
            C[C_GPS_SEQ] = (seq + 1) & 0xF
            C[C_GPS_SEQ_LAST] = seq
            epoch_mod = tick & 0xFF
            C[C_GPS_WEEK], C[C_GPS_TOW], C[C_GPS_FIX], C[C_GPS_EPOCH] = week, tow_ms, fix, epoch_mod
            # ---- flight software: the GPS driver (stages.drivers: ingest, the GPS group, the store)
            C[C_FRAMES] += 4
            C[C_COMPLETE] += 1
            valid = 1 if fix != 0 else 0
            ok = valid == 1 and fix == 2
            gps_s = week * 604800.0 + tow_ms * 1e-3
            te = sample_time_s_kernel(t_us, (tick % 65536) % 256, epoch_mod, tick_us)
            if not ok:
                C[C_INVALID] += 1
            if F[F_GPS_PRESENT] == 1.0 and te < F[F_GPS_T]:
                C[C_STALE] += 1
            else:
                for i in range(3):
                    gps_value[i] = counts[i] * K[K_POS_FACTOR] + K[K_POS_OFFSET]
                    gps_value[3 + i] = counts[3 + i] * K[K_VEL_FACTOR] + K[K_VEL_OFFSET]
                gps_value[6] = gps_s
                F[F_GPS_T] = te
                F[F_GPS_VALID] = 1.0 if ok else 0.0
                F[F_GPS_PRESENT] = 1.0
                if ok:
                    F[F_LAST_VALID_GPS] = te
            if ok:
                C[C_FIXES] += 1
        # ---- flight software: the cycle (core.FlightSoftware.cycle, orbit-only)
        t_s = t_us * 1e-6
        F[F_T_S] = t_s
        C[C_CYCLES] += 1
        # stages: control.book_propellant, estimation.orbit
        mass = K[K_MASS_CFG] - F[F_PROP_USED]
        if F[F_THRUST_ON] == 1.0:
            F[F_PROP_USED] += F[F_THRUST_CMD] * dt / (K[K_ISP] * K[K_FSW_G0])
        thrust_t = F[F_THRUST_CMD] * K[K_DIR] if F[F_THRUST_ON] == 1.0 else 0.0
        xn, Pn = predict_kernel(ekf_x, ekf_P, ekf_p, K[K_CDA], K[K_MASS_NOM], mass, thrust_t, dt, K[K_Q])
        ekf_x[:] = xn
        ekf_P[:, :] = Pn
        F[F_EKF_T] += dt
        fresh = F[F_GPS_PRESENT] == 1.0 and F[F_GPS_VALID] == 1.0 and not (t_s - F[F_GPS_T] > 0.5 * dt)
        if fresh and not (F[F_GPS_T] < F[F_GPS_USED_T] + 1.0 - 1e-6):
            r, v = gps_fix_eci(gps_value, c_gcrf_tod, K[K_EQEQ], t_s - F[F_GPS_T])
            F[F_GPS_USED_T] = F[F_GPS_T]
            F[F_GPS_VALID] = 0.0                 # consumed
            F[F_EKF_T] = t_s
            y = np.empty(6)
            y[0:3] = r
            y[3:6] = v
            xu, Pu, nu, S, nis = update_kernel(ekf_x, ekf_P, y, ekf_R)
            ekf_x[:] = xu
            ekf_P[:, :] = Pu
            nu_out[:] = nu
            S_out[:, :] = S
            F[F_NIS] = nis
            C[C_UPDATES] += 1
        # modes.sensor_health (gps the only fitted sensor) and the degraded flag of modes.step
        stale = 1.0 if t_s - F[F_LAST_VALID_GPS] > K[K_TIMEOUT] else 0.0
        F[F_STALE] = stale
        F[F_DEGRADED] = 1.0 if stale != 0.0 else 0.0
        # control.step, nominal: the energy controller at 10 Hz, held in between
        if t_us >= F[F_NEXT_THRUST_US]:
            F[F_NEXT_THRUST_US] = t_us - t_us % 100_000 + 100_000
            t_clamped, e_minus, t_cmd = energy_thrust_kernel(K[K_ET], K[K_GAIN], K[K_NORMALISED] == 1.0, K[K_TMIN],
                                                             K[K_TMAX], ekf_x[0:3], ekf_x[3:6], ekf_p, K[K_DIR])
            F[F_ENERGY_ERR] = e_minus
            F[F_THRUST_CMD] = t_clamped
            F[F_WANTS] = 0.0 if (K[K_OFF_SURPLUS] == 1.0 and t_cmd < K[K_TMIN]) else 1.0
        F[F_THRUST_ON] = F[F_WANTS]
        # commands.encode: THRUST_CMD raw, as the codec quantises it; the plant decodes it
        x_cmd = F[F_THRUST_CMD] if F[F_THRUST_ON] == 1.0 else 0.0
        raw = quantise_kernel(x_cmd, K[K_THR_FACTOR], K[K_THR_OFFSET], K[K_THR_LO], K[K_THR_HI])
        C[C_TICKS] += 1
        # ---- plant: the command, the thrusters, the orbit step (Plant.step, thrusting)
        i_thr = int(K[K_THRUSTER_ID])
        on[i_thr] = F[F_THRUST_ON] == 1.0
        command_N[i_thr] = raw * K[K_THR_FACTOR] + K[K_THR_OFFSET]
        # (Plant.step: plant.tick's thrusting tick, the orbit step, the mass update)
        F[F_DELTA_V] += thrust_tick_kernel(P, th_table, on, command_N, propellant_kg, thrust_N, impulse_Ns,
                                           noise_u, noise_row, th_dir, th_pos, dt, K[K_PLANT_G0])
        done, flags = forces.orbit_run(P, wmm, qpos, qvel, dipole_cmd, 1, P[forces.T_US] + tick_us)
        prop, _ = mass_update_kernel(P, held_prop, K[K_DRY_MASS], tank_share, propellant_kg)
        if flags:
            C[C_FLAGS] = flags
            return n + 1, STOP_FLAGS             # the run's stops are checked after the refresh
        x = forces.X_ORBIT
        code = plant_stop_code(P, P[x:x + 3], P[x + 3:x + 6], prop, limits)
        if code != NO_STOP:
            C[C_PLANT_STOP] = code
            return n + 1, STOP_PLANT
    return n_max, DONE


def eligible(plant, suite, fsw: FlightSoftware) -> str | None:
    """Why this run cannot take express ticks (None: it can). Checked once per run."""
    if plant.fidelity != "orbit":
        return "fidelity is not orbit"
    if len(suite.sensors) != 1 or not isinstance(suite.sensors[0], GpsReceiver):
        return "sensors other than one GPS receiver"
    gps = suite.sensors[0]
    sp = gps.spec
    if sp.timing.latency_ticks != 0 or sp.availability.dropout_frac > 0 or sp.availability.outages_us:
        return "GPS latency, dropouts or outages"
    if not np.array_equal(sp.errors.gain, np.eye(6)):
        return "GPS scale or misalignment errors"
    c = fsw.cfg
    if c.adcs != "external" or tuple(c.sensors_fitted) != ("gps",):
        return "flight software with onboard attitude"
    if c.orbit_filter != "ekf":
        return f"orbit filter {c.orbit_filter!r} (the loop composes the EKF's kernels)"
    if not plant.spec.thrusters or c.thruster_id >= len(plant.spec.thrusters):
        return "no thruster for the flight software's command"
    if not fsw.reference_window_s > 0:
        return "onboard reference terms evaluated every cycle"
    return None


class ExpressTicks:
    """Runs quiet ticks of a `direct` run through `express_loop` and keeps every Python
    object (plant, GPS receiver, flight software, link counters) exactly as the Python
    path would have left it."""

    def __init__(self, plant, suite, fsw: FlightSoftware, link, plant_stops: PlantStops):
        self.plant, self.fsw, self.link, self.plant_stops = plant, fsw, link, plant_stops
        self.gps: GpsReceiver = suite.sensors[0]
        self.views = plant.state_views()
        self.plant_code = NO_STOP    # the plant condition that ended the last call (STOP_PLANT)
        self.tbuf = np.empty(plant.truth_width)
        codec = fsw.codec
        K = np.zeros(N_K)
        K[K_TICK_US] = plant.tick_us
        K[K_FSW_G0] = FSW_G0_MPS2
        gsp = self.gps.spec
        K[K_GPS_PERIOD] = gsp.timing.period_ticks
        K[K_GPS_PHASE] = gsp.timing.phase_ticks
        K[K_TTFF_US] = gsp.ttff_us
        sig = codec.signal
        pos = [sig("GPS_POS_XY", "x"), sig("GPS_POS_XY", "y"), sig("GPS_POS_Z_VX", "z")]
        vel = [sig("GPS_POS_Z_VX", "vx"), sig("GPS_VEL_YZ", "vy"), sig("GPS_VEL_YZ", "vz")]
        # one conversion per field: the loop converts all three axes with it
        assert len({(s.factor, s.offset) for s in pos}) == 1 and len({(s.factor, s.offset) for s in vel}) == 1
        K[K_POS_FACTOR], K[K_POS_OFFSET] = pos[0].factor, pos[0].offset
        K[K_VEL_FACTOR], K[K_VEL_OFFSET] = vel[0].factor, vel[0].offset
        thrust = sig("THRUST_CMD", "thrust")
        K[K_THR_FACTOR], K[K_THR_OFFSET] = thrust.factor, thrust.offset
        K[K_THR_LO], K[K_THR_HI] = thrust.raw_min, thrust.raw_max
        K[K_DRY_MASS] = self.views.dry_mass_kg
        K[K_PLANT_G0] = G0_MPS2
        self.K = K
        self.F = np.zeros(N_F)
        self.C = np.zeros(N_C, dtype=np.int64)
        self.nu = np.zeros(6)
        self.S = np.zeros((6, 6))
        self.gps_value = np.zeros(7)
        self.ticks = 0

    def ready(self) -> bool:
        """Whether the flight software is in the state the loop reproduces: nominal
        flight on an initialised orbit EKF, nothing planned or queued."""
        f = self.fsw
        return (f.ekf is not None and f.energy_spec is not None and f.epoch_jd_utc is not None
                and f.burn is None and f.burn_index >= len(f.burn_queue) and not f.pending
                and MODES[f.mode] == "nominal" and f.tick_us == self.plant.tick_us
                # refused input or a failed stage lately: the Python path, which checks its input
                and not f.troubled(f.t_s))

    def end_check(self) -> bool:
        """The end of the flight software's cycle the loop does not compose: its phase-end
        check (firmware_sim.stages.modes.Modes.end_check) on the state the last express
        tick left. True when it declared the phase done."""
        f = self.fsw
        return bool(f.guard.run("modes", None, None, f.modes.end_check, f.t_s, f.ekf, f.energy_spec))

    def run(self, tick0: int, n_max: int, config_frames: int = 0) -> tuple[int, int]:
        """Up to n_max ticks from tick0 (the caller keeps log and period-start ticks
        alone, and has logged the first tick's truth row); `config_frames`: the
        BENCH_CONFIG / BENCH_EPOCH frames the first tick delivers (counted; the
        epoch they carry is already known). Runs at least one tick; returns (ticks
        done, stop code); the plant's ΔV goes on being summed tick by tick as its
        thrusting tick sums it (`Plant.delta_v_mps`)."""
        plant, fsw, gps, F, C, K = self.plant, self.fsw, self.gps, self.F, self.C, self.K
        P = plant.P
        st = plant.thrusters
        err = gps.err
        # ---- random numbers: a used-up block is refilled now instead of at its next
        # draw (the same numbers: each stream is read in the same order either way)
        ensure_block(gps.spec.errors, err)
        st.refill_noise()
        jd_now = float(P[forces.JD_UTC])
        K[K_DAT] = gps.tai_minus_utc_s(jd_now)
        K[K_DAT_DAY] = utc_day_key(jd_now)
        K[K_DT] = fsw.tick_us * 1e-6            # the flight software's tick (BENCH_CONFIG), = the plant's
        t_s = plant.t_us * 1e-6
        slow = fsw.slow_terms(t_s)
        K[K_EQEQ] = slow.eqeq_rad
        K[K_WIN] = fsw.reference_window_s
        K[K_WIN_KEY] = math.floor(t_s / fsw.reference_window_s)
        es = fsw.energy_spec
        K[K_ET], K[K_GAIN], K[K_NORMALISED] = es.target_energy_m2ps2, es.gain, float(es.gain_form == "normalised")
        K[K_TMIN], K[K_TMAX] = es.t_min_N, es.t_max_N
        c = fsw.cfg   # read every call: a parameter set between calls takes effect as in the cycle
        K[K_OFF_SURPLUS] = float(bool(c.energy_off_when_surplus))
        K[K_MASS_CFG], K[K_ISP], K[K_TIMEOUT] = c.mass_kg, c.isp_s, c.sensor_timeout_s
        K[K_THRUSTER_ID], K[K_DIR] = c.thruster_id, c.energy_direction
        spec = fsw.ekf_spec
        K[K_Q], K[K_CDA], K[K_MASS_NOM] = spec.q_sqrt_m_s1p5, spec.force.cd_area_m2, spec.force.mass_kg
        F[F_T_S] = fsw.t_s
        F[F_PROP_USED] = fsw.propellant_used_kg
        F[F_THRUST_CMD] = fsw.thrust_cmd_N
        F[F_THRUST_ON] = float(fsw.thrust_on)
        F[F_ENERGY_ERR] = fsw.energy_error
        F[F_WANTS] = float(fsw.control.energy_wants_thrust)
        F[F_NEXT_THRUST_US] = fsw.control.next_thrust_us
        F[F_GPS_USED_T] = fsw.estimation.gps_used_t_s
        g = fsw.samples.get("gps")
        if g is not None:
            F[F_GPS_T], F[F_GPS_VALID], F[F_GPS_PRESENT] = g.t_s, float(g.valid), 1.0
            self.gps_value[:] = g.value
        else:
            F[F_GPS_T], F[F_GPS_VALID], F[F_GPS_PRESENT] = math.nan, 0.0, 0.0
        F[F_LAST_VALID_GPS] = fsw.last_valid_t.get("gps", 0.0)
        F[F_EKF_T] = fsw.ekf.t_s
        F[F_NIS] = fsw.last_gps_update.nis if fsw.last_gps_update is not None else math.nan
        F[F_STALE], F[F_DEGRADED] = fsw.stale_mask, float(fsw.degraded)
        F[F_DELTA_V] = plant.delta_v_mps
        C[:] = 0
        C[C_GPS_ROW], C[C_GPS_SEQ] = err.row, gps.state.seq
        ekf_x = fsw.ekf.x.copy()
        ekf_P = fsw.ekf.P.copy()
        v = self.views
        n, code = express_loop(tick0, n_max, P, v.wmm, v.qpos, v.qvel, plant.dipole_cmd, self.tbuf,
                               st.table, st.direction_body, st.position_body_m, v.held_propellant_kg,
                               v.tank_share, st.on, st.command_N, st.propellant_kg, st.thrust_N, st.impulse_Ns,
                               st.noise_u, st.noise_row, err.block_total, self.gps_value, ekf_x, ekf_P, spec.R,
                               spec.force.packed, slow.c_gcrf_tod, self.nu, self.S, F, C, K,
                               self.plant_stops.limits)
        # ---- state out: every object as the Python path leaves it
        fsw.t_s = F[F_T_S]
        fsw.propellant_used_kg = F[F_PROP_USED]
        fsw.thrust_cmd_N = F[F_THRUST_CMD]
        fsw.thrust_on = bool(F[F_THRUST_ON])
        fsw.energy_error = F[F_ENERGY_ERR]
        fsw.control.energy_wants_thrust = bool(F[F_WANTS])
        fsw.control.next_thrust_us = int(F[F_NEXT_THRUST_US])
        fsw.estimation.gps_used_t_s = F[F_GPS_USED_T]
        if F[F_GPS_PRESENT] == 1.0:
            fsw.samples["gps"] = Sample(F[F_GPS_T], self.gps_value.copy(), bool(F[F_GPS_VALID]))
        if F[F_LAST_VALID_GPS] != 0.0 or "gps" in fsw.last_valid_t:
            fsw.last_valid_t["gps"] = F[F_LAST_VALID_GPS]
        fsw.ekf.x, fsw.ekf.P, fsw.ekf.t_s = ekf_x, ekf_P, F[F_EKF_T]
        if C[C_UPDATES]:
            fsw.last_gps_update = GpsUpdate(self.nu.copy(), self.S.copy(), float(F[F_NIS]))
        fsw.stale_mask, fsw.degraded = int(F[F_STALE]), bool(F[F_DEGRADED])
        cnt = fsw.counters
        cnt["frames"] += int(C[C_FRAMES]) + int(config_frames)
        cnt["invalid"] += int(C[C_INVALID])
        cnt["gps_fixes"] += int(C[C_FIXES])
        cnt["gps_updates"] += int(C[C_UPDATES])
        cnt["cycles"] += int(C[C_CYCLES])
        cnt["stale"] += int(C[C_STALE])
        fsw.assemblers["GPS"].stats["complete"] += int(C[C_COMPLETE])
        err.row = int(C[C_GPS_ROW])
        gps.state.seq = int(C[C_GPS_SEQ])
        if C[C_COMPLETE]:
            gps.state.last_frames = _LazyFrames(self._last_gps_frames, C.copy(), self.gps_value.copy())
        plant.thrusters_changed()
        plant.delta_v_mps = float(F[F_DELTA_V])
        stats = self.link.link.stats
        stats["ticks"] += n
        stats["acked"] += n
        self.ticks += n
        self.plant_code = int(C[C_PLANT_STOP])
        if code == STOP_FLAGS:
            plant.serve(int(C[C_FLAGS]), P[forces.T_US])
            # the Python loop checks the run's stops after the refresh: so here
            self.plant_code = self.plant_stops.code(plant)
            if self.plant_code != NO_STOP:
                code = STOP_PLANT
        return n, code

    def _last_gps_frames(self, C, v) -> list:
        trailer = {"epoch_mod": int(C[C_GPS_EPOCH]), "seq": int(C[C_GPS_SEQ_LAST]), "fault": 0}
        valid = int(C[C_GPS_FIX] != 0)
        K = self.K
        cnt = [int(round((v[i] - K[K_POS_OFFSET]) / K[K_POS_FACTOR])) for i in range(3)] + \
              [int(round((v[3 + i] - K[K_VEL_OFFSET]) / K[K_VEL_FACTOR])) for i in range(3)]
        return [("GPS_TIME", {"week": int(C[C_GPS_WEEK]), "tow_ms": int(C[C_GPS_TOW]), "valid": valid,
                              "fix": int(C[C_GPS_FIX]), **trailer}),
                ("GPS_POS_XY", {"x": cnt[0], "y": cnt[1]}),
                ("GPS_POS_Z_VX", {"z": cnt[2], "vx": cnt[3]}),
                ("GPS_VEL_YZ", {"vy": cnt[4], "vz": cnt[5]})]


class _LazyFrames:
    """The GPS receiver's last frames (what a `stuck` fault freezes), built only if
    someone iterates them: express ticks would otherwise build them every call."""

    def __init__(self, build, C, v):
        self._args = (build, C, v)
        self._frames = None

    def __iter__(self):
        if self._frames is None:
            build, C, v = self._args
            self._frames = build(C, v)
        return iter(self._frames)
