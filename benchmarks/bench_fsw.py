"""Speed figures of the flight-software algorithms (per call, after warm-up).

``run()`` returns flat figures in µs for the calls the flight software makes
every 0.1 s (orbit EKF predict with its Riccati step, attitude control, MEKF
step) and at 1 Hz (QUEST, orbit EKF GPS update, WMM field)."""
from __future__ import annotations

import time

import numpy as np


def _per_call_us(fn, n):
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def run() -> dict:
    from firmware_sim.attitude import quest, weights_from_sigma
    from firmware_sim.attitude.control import AttitudeControlSpec, target_velocity, wheel_control
    from firmware_sim.attitude.mekf import MekfSpec, MekfState, propagate, update_vector
    from firmware_sim.onboard import field_ecef_nT, load_wmm, sun_position_eci_m
    from firmware_sim.orbit import (EnergyControllerSpec, OrbitEkfSpec, OrbitEkfState,
                                    energy_thrust, predict, target_energy, update_gps)

    r = np.array([5356.261e3, 1948.983e3, 3310.326e3])
    v = np.array([-4476.052, 4317.133, 4680.555])
    b = np.array([[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]])
    w = weights_from_sigma([0.05, 0.017])
    spec_o = OrbitEkfSpec()
    st_o = OrbitEkfState.initial(0.0, r, v, 1.0, 0.01)
    spec_m = MekfSpec()
    st_m = MekfState.initial(0.0, [1.0, 0, 0, 0], np.zeros(3), 0.01, 1e-4)
    J = np.diag([0.0333, 0.0333, 0.00667])
    spec_c = AttitudeControlSpec(J, 6.7e-4, 6e-3)
    tgt = target_velocity(r, v, [-1.0, 0, 0])
    q = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    wb, hw = np.array([1e-3, -2e-3, 5e-4]), np.array([1e-4, 0, -2e-4])
    spec_e = EnergyControllerSpec(target_energy(r, v))
    wmm = load_wmm()

    def mekf_step():
        propagate(spec_m, st_m, wb, 0.1)
        update_vector(st_m, [0.6, 0.0, 0.8], [0.6, 0.0, 0.8], 0.01)

    def control():
        wheel_control(spec_c, q, wb, hw, target_velocity(r, v, [-1.0, 0, 0]))

    return {
        "quest_us": _per_call_us(lambda: quest(b, b, w), 5000),
        "mekf_step_us": _per_call_us(mekf_step, 5000),
        "orbit_ekf_predict_0p1s_us": _per_call_us(lambda: predict(spec_o, st_o, 0.1, 1e-4, 3.9), 20000),
        "orbit_ekf_update_us": _per_call_us(lambda: update_gps(spec_o, st_o, st_o.x[:3], st_o.x[3:]), 5000),
        "attitude_control_us": _per_call_us(lambda: wheel_control(spec_c, q, wb, hw, tgt), 20000),
        "attitude_control_with_ntw_target_us": _per_call_us(control, 5000),
        "energy_controller_us": _per_call_us(lambda: energy_thrust(spec_e, r, v), 20000),
        "wmm_field_us": _per_call_us(lambda: field_ecef_nT(wmm, r, 2026.5), 5000),
        "sun_ephemeris_us": _per_call_us(lambda: sun_position_eci_m(2461000.5), 5000),
    }


if __name__ == "__main__":
    for k, val in run().items():
        print(f"{k}: {val:.2f}")
