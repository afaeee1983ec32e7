"""Manoeuvre mode and in-flight thrust determination of the flight software, against
plant-simulated burns (firmware_sim.manoeuvre through FlightSoftware.cycle).

References: seed thesis 001 §6.1 (extract-001 §6.1/§10 item 3: chemical mode, 0.25 N,
5 s burn along ĥ centred on θ = 90°, perfect 1 Hz GPS, true attitude: thrust error
< 0.14 %), the plant's own delivered impulse and propellant (plant.actuators:
dm = F dt / (Isp g0)), and the truth attitude and orbit normal of the 6-DOF plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.run.build import spacecraft_of
from firmware_sim.config import BurnConfig
from plant.plant import quat_to_matrix
from test_fsw_core import SLOW_TUMBLE, Loop, scenario

# body +z (the thruster) onto +x of the velocity frame, the orbit normal W = ĥ:
# R_err = R_y(+90°) (plant.forces.velocity_pointing: R = R_vel R_err)
Q_THRUSTER_ON_H = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])


def _chemical(scn, thrust_max_N=0.3):
    """The scenario's 3U with a chemical-mode thruster (seed 001: 0.25 N; Isp 220 s
    assumed, the seed gives none), no thrust noise."""
    spec = spacecraft_of(scn)
    data = spec.model_dump()
    data["thrusters"][0].update(thrust_min_N=0.0, thrust_max_N=thrust_max_N, isp_s=220.0, noise_frac=0.0,
                                propellant_kg=0.17)
    return type(spec).model_validate(data)


def _thrust_ticks(loop) -> list[int]:
    return [k for k, cmds in enumerate(loop.answers) for name, raw in cmds if name == "THRUST_CMD" and raw["on"]]


SEED001_ORBIT = ('run.fidelity="orbit"', 'sensors.gps.params="ideal"', "attitude.w_body_degps=[0.0,0.0,0.0]",
                 "orbit.true_anomaly_deg=88.5")


def test_chemical_raan_burn_seed001_thrust_recovered_within_0p14_percent():
    """Seed 001 §6.1 chemical case: 0.25 N for 5 s along ĥ centred on θ = 90°, ideal 1 Hz
    GPS, true attitude (orbit fidelity, thruster held on ĥ). The burn fires for exactly
    50 ticks (5 s at 10 Hz) and delivers 1.25 N s; the coast-referenced RAAN estimate
    (firmware_sim.thrust.raan_thrust_coast_referenced on the orbit EKF) recovers 0.25 N
    within the seed's 0.14 %; Eq. 3.4 itself stays within 1 % (extract-001 §9 finds
    +0.3 % for it in a simplified model). The flight software's propellant book-keeping
    matches the plant's (same Isp and g0) within 1e-9 kg."""
    scn = scenario(*SEED001_ORBIT)
    burn = BurnConfig(duration_s=5.0, thrust_N=0.25, true_latitude_deg=90.0, not_before_s=5.0,
                      direction="normal", kind="raan")
    loop = Loop(scn, dict(mode_sequence=("sun_point",), burns=(burn,), burn_lead_s=15.0, thrust_est_window_s=60.0),
                spec=_chemical(scn), fidelity="orbit", pointing_error_q=Q_THRUSTER_ON_H)
    loop.fsw.thrust_truth_N = 0.25
    prop0 = loop.plant.propellant_kg()
    loop.run(880)
    on = _thrust_ticks(loop)
    assert len(on) == 50 and on == list(range(on[0], on[0] + 50))
    # the burn's middle falls on θ = 90° (planner: θ̇ = h/r²), within one tick of arc
    k_mid = on[0] + 25
    tr = loop.truths[k_mid]
    r, v = tr.r_eci_m, tr.v_eci_mps
    h = np.cross(r, v)
    node = np.cross([0.0, 0.0, 1.0], h)
    u = math.atan2(np.cross(node, r) @ h / np.linalg.norm(h), node @ r)
    assert math.degrees(u) == pytest.approx(90.0, abs=0.02)
    assert loop.plant.thrusters.impulse_Ns[0] == pytest.approx(1.25, rel=1e-12)
    fin = loop.fsw.last_burn
    assert fin is not None and fin.finished
    coast = fin.estimates["raan_coast"]
    assert abs(coast.error_pct) < 0.14
    assert abs(fin.estimates["raan"].error_pct) < 1.0
    assert loop.telemetry[-1]["thrust_est_raan_coast_N"] == coast.thrust_N
    assert loop.fsw.propellant_used_kg == pytest.approx(prop0 - loop.plant.propellant_kg(), abs=1e-9)
    # back to the mode before the burn, through the manoeuvre mode
    modes = [r["mode_name"] for r in loop.telemetry]
    assert modes[on[0]] == "manoeuvre" and modes[-1] == "sun_point"


def test_along_track_burn_energy_and_accelerometer_estimates():
    """A 0.04 N, 20 s along-track burn (accelerations within the accelerometer's
    ±0.052 m/s² range, protocols/cubesat.dbc), true attitude. The energy estimate
    (firmware_sim.thrust.along_track_thrust on the orbit EKF) recovers the thrust within
    1 % (the onboard zonal model's pole lies along GCRF z, which lets its energy drift by
    ~0.2 m²/s³ against the plant's field: 0.4 % of this burn's ΔE over the window), and
    the accelerometer estimate within 0.3 % (its 0.1 % scale error and µg bias)."""
    scn = scenario(*SEED001_ORBIT)
    burn = BurnConfig(duration_s=20.0, thrust_N=0.04, start_s=20.0, direction="along")
    loop = Loop(scn, dict(mode_sequence=("sun_point",), burns=(burn,), burn_lead_s=15.0, thrust_est_window_s=10.0),
                spec=_chemical(scn), fidelity="orbit")
    loop.fsw.thrust_truth_N = 0.04
    loop.run(560)
    assert len(_thrust_ticks(loop)) == 200
    fin = loop.fsw.last_burn
    assert fin is not None and fin.finished
    assert abs(fin.estimates["along"].error_pct) < 1.0
    assert abs(fin.estimates["accel"].error_pct) < 0.3
    assert len(fin.estimates) == 2   # no RAAN estimate for an along-track burn, no lever for a spin-up


def test_six_dof_burn_slews_the_thruster_onto_the_orbit_normal():
    """6-DOF plant, the scenario's electrospray (0.15 mN for 10 s along ĥ at t = 150 s):
    the flight software enters the manoeuvre mode one lead ahead, slews with its wheels,
    fires exactly 100 ticks only once its thruster axis is within burn_pointing_ok_rad (2°),
    and the TRUE thruster axis lies within 3° of the TRUE orbit normal throughout the
    burn. The plant's delivered impulse is 1.5e-3 N s within its ±0.2 % thrust noise."""
    scn = scenario(*SLOW_TUMBLE)
    burn = BurnConfig(duration_s=10.0, thrust_N=1.5e-4, start_s=150.0, direction="normal", kind="raan")
    loop = Loop(scn, dict(hold_s=5.0, mode_sequence=("detumble", "sun_point"), burns=(burn,), burn_lead_s=145.0,
                          thrust_est_window_s=5.0))
    loop.run(1800)
    on = _thrust_ticks(loop)
    assert len(on) == 100 and on == list(range(on[0], on[0] + 100))
    tm = loop.telemetry
    # fires at the planned start, or at the first tick after it with the axis in range
    assert 1500 <= on[0] < 1500 + 150
    assert tm[on[0]]["thrust_axis_error_deg"] < math.degrees(loop.cfg.burn_pointing_ok_rad)
    assert on[0] == 1500 or tm[on[0] - 1]["thrust_axis_error_deg"] >= math.degrees(loop.cfg.burn_pointing_ok_rad)
    axis = np.asarray(loop.cfg.thruster_axis_body)
    worst = 0.0
    for k in on:
        tr = loop.truths[k]
        h = np.cross(tr.r_eci_m, tr.v_eci_mps)
        a = quat_to_matrix(np.asarray(tr.q_ib)) @ axis
        worst = max(worst, math.degrees(math.acos(np.clip(a @ h / np.linalg.norm(h), -1, 1))))
    assert worst < 3.0, worst
    assert loop.plant.thrusters.impulse_Ns[0] == pytest.approx(1.5e-3, rel=2e-3)
    modes = [r["mode_name"] for r in loop.telemetry]
    assert "manoeuvre" in modes[:100] and modes[-1] == "sun_point"


def test_spinup_burn_thrust_from_the_angular_momentum_change():
    """Seed 001 Eq. 3.9 (attitude-change manoeuvre): an offset thruster (5 cm off the
    thrust line, 6-DOF plant, 0.15 mN for 20 s) spins the free body up while the wheels
    hold (no torque command, magnetorquers off); F = I_a Δω/(ℓ Δt) on the momentum about
    the torque axis, â·(J ω + h_w) from the gyro and the tachometers, recovers the thrust
    within 5 % and within 2σ of its stated uncertainty. Seed 001 reaches < 0.6 % with a
    perfect gyro and no disturbances; here the gravity-gradient and aerodynamic torques,
    neglected by Eq. 3.9, remain. While firing, the wheels only keep the rate on â
    (manoeuvre.spinup_hold_torque): their torque has no component along â (Euler's
    equation then gives d(â·H)/dt = â·τ exactly, Markley & Crassidis 2014 eq. 3.147)."""
    scn = scenario(*SLOW_TUMBLE)
    spec = spacecraft_of(scn)
    data = spec.model_dump()
    data["thrusters"][0].update(position_m=[0.0, 0.05, -0.17025], noise_frac=0.0)
    spec = type(spec).model_validate(data)
    burn = BurnConfig(duration_s=20.0, thrust_N=1.5e-4, start_s=140.0, direction="along", kind="spinup")
    loop = Loop(scn, dict(hold_s=5.0, mode_sequence=("detumble", "sun_point"), burns=(burn,), burn_lead_s=135.0,
                          thrust_est_window_s=2.0), spec=spec)
    loop.fsw.thrust_truth_N = 1.5e-4
    assert loop.fsw.lever_m == pytest.approx(0.05, rel=1e-9)
    loop.run(1650)
    on = _thrust_ticks(loop)
    assert len(on) == 200
    # while the thruster fires the wheels act only across the torque axis
    a = loop.fsw.torque_axis
    for k in on:
        tau = np.array([loop.telemetry[k][f"wheel_torque_cmd_Nm_{i}"] for i in range(3)])
        assert abs(float(a @ (loop.fsw.wheel_axes.T @ tau))) < 1e-12
    est = loop.fsw.last_burn.estimates["spinup"]
    assert abs(est.error_pct) < 5.0
    assert abs(est.error_N) < 2.0 * est.sigma_N


def test_burn_never_pointed_is_aborted_after_one_lead_and_the_mode_restored():
    """Reference: the manoeuvre rule of firmware_sim.core: thrust only with the thruster
    axis within burn_pointing_ok_rad of the burn direction; a burn not started within
    burn_lead_s after its planned start is aborted. In the orbit fidelity without a
    pointing error the thruster stays on T̂, 90° from the requested ĥ: no thrust at all,
    abort at start + lead (within one tick), back to sun_point."""
    scn = scenario(*SEED001_ORBIT)
    burn = BurnConfig(duration_s=5.0, thrust_N=0.25, start_s=10.0, direction="normal", kind="raan")
    loop = Loop(scn, dict(mode_sequence=("sun_point",), burns=(burn,), burn_lead_s=5.0),
                spec=_chemical(scn), fidelity="orbit")
    loop.run(200)
    assert _thrust_ticks(loop) == []
    assert loop.fsw.counters["burns_aborted"] == 1
    t_abort = next(t for t, text in loop.fsw.events if "aborted" in text)
    assert t_abort == pytest.approx(15.1, abs=0.11)
    assert abs(loop.telemetry[-1]["thrust_axis_error_deg"] - 90.0) < 2.0
    assert loop.telemetry[-1]["mode_name"] == "sun_point"
