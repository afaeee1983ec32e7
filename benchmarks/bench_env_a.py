"""Speed of the truth environment, part A: time, frames, gravity, Sun/eclipse.

Per-call figures in microseconds, measured with time.perf_counter over many calls
after numba warm-up. ``*_kernel_us`` is the cost inside compiled code (the kernel
called in an njit loop, as the plant's numba cfunc will call it); ``*_us`` without
that suffix includes the Python call.
"""

from __future__ import annotations

import time

import numba as nb
import numpy as np

from plant.environment import frames as fr
from plant.environment import gravity as gr
from plant.environment import sun as su
from plant.environment import time as tm

R_GCRF = np.array([5356261.0, 1948983.0, 3310326.0])
S_SUN = np.array([1.47e11, 2.1e10, 9.0e9])


@nb.njit(cache=True)
def _loop_zonal(n, mu, r_eq, j):
    out = np.empty(3)
    acc = 0.0
    for i in range(n):
        gr.accel_zonal_kernel(5356261.0 + i * 1e-3, 1948983.0, 3310326.0, mu, r_eq, j, out)
        acc += out[0]
    return acc


@nb.njit(cache=True)
def _loop_sh(n, mu, r_eq, c, s, n_max):
    out = np.empty(3)
    acc = 0.0
    for i in range(n):
        gr.accel_sh_kernel(5356261.0 + i * 1e-3, 1948983.0, 3310326.0, mu, r_eq, c, s, n_max, out)
        acc += out[0]
    return acc


@nb.njit(cache=True)
def _loop_sh_gcrf(n, r, rot, mu, r_eq, c, s, n_max):
    out = np.empty(3)
    acc = 0.0
    for i in range(n):
        r[0] += 1e-3
        gr.accel_sh_gcrf_kernel(r, rot, mu, r_eq, c, s, n_max, out)
        acc += out[0]
    return acc


@nb.njit(cache=True)
def _loop_sun_shadow(n, r_sat):
    r_sun = np.empty(3)
    acc = 0.0
    for i in range(n):
        su.sun_position_almanac_gcrf_kernel(2461024.5 + i * 1e-6, r_sun)
        acc += su.shadow_fraction_conical_kernel(r_sat, r_sun, 6.957e8, 6378137.0)
    return acc


@nb.njit(cache=True)
def _loop_shadow(n, r_sat, r_sun):
    acc = 0.0
    for i in range(n):
        r_sat[1] += 1e-3
        acc += su.shadow_fraction_conical_kernel(r_sat, r_sun, 6.957e8, 6378137.0)
    return acc


@nb.njit(cache=True)
def _loop_geodetic(n):
    out = np.empty(3)
    acc = 0.0
    for i in range(n):
        fr.ecef_to_geodetic_kernel(5356261.0 + i * 1e-3, 1948983.0, 3310326.0, out)
        acc += out[2]
    return acc


def _per_call_us(fn, n):
    fn(max(1, n // 100))                 # warm-up (compilation, caches)
    t0 = time.perf_counter()
    fn(n)
    return (time.perf_counter() - t0) / n * 1e6


def run() -> dict:
    field = gr.load_jgm3(20)
    j = np.ascontiguousarray(gr.J_ZONAL_EGM96)
    rot, _ = fr.gcrf_to_itrf(2461024.5, 0.3)
    r_night = np.array([-7.0e6, 6.37e6, 0.0])
    figures = {
        "gravity_zonal_kernel_us": _per_call_us(lambda n: _loop_zonal(n, gr.GM_EARTH_M3PS2, gr.R_EQ_EGM96_M, j), 200_000),
        "gravity_sh20_kernel_us": _per_call_us(
            lambda n: _loop_sh(n, field.mu, field.r_eq, field.c, field.s, 20), 20_000),
        "gravity_sh20_gcrf_kernel_us": _per_call_us(
            lambda n: _loop_sh_gcrf(n, R_GCRF.copy(), rot, field.mu, field.r_eq, field.c, field.s, 20), 20_000),
        "gravity_sh8_kernel_us": _per_call_us(
            lambda n: _loop_sh(n, field.mu, field.r_eq, field.c, field.s, 8), 50_000),
        "frames_geodetic_kernel_us": _per_call_us(_loop_geodetic, 200_000),
        "sun_almanac_shadow_kernel_us": _per_call_us(lambda n: _loop_sun_shadow(n, r_night), 200_000),
        "sun_shadow_conical_kernel_us": _per_call_us(
            lambda n: _loop_shadow(n, np.array([-7.0e6, 6.37e6, 0.0]), S_SUN), 200_000),
    }

    def py_loop(call, n):
        def f(k):
            for _ in range(k):
                call()
        return _per_call_us(f, n)

    out3 = np.empty(3)
    figures["gravity_zonal_us"] = py_loop(
        lambda: gr.accel_zonal_kernel(R_GCRF[0], R_GCRF[1], R_GCRF[2], gr.GM_EARTH_M3PS2, gr.R_EQ_EGM96_M, j, out3), 20_000)
    figures["gravity_sh20_us"] = py_loop(
        lambda: gr.accel_sh_kernel(R_GCRF[0], R_GCRF[1], R_GCRF[2], field.mu, field.r_eq, field.c, field.s, 20, out3),
        5_000)
    cache = fr.GcrfItrfCache(60.0)
    counter = iter(range(10**9))
    figures["frames_gcrf_itrf_cached_us"] = py_loop(
        lambda: cache.gcrf_to_itrf(2461024.5, 0.3 + next(counter) * 0.01 / 86400.0), 5_000)
    figures["frames_gcrf_itrf_full_us"] = py_loop(lambda: fr.gcrf_to_itrf(2461024.5, 0.3), 500)
    figures["sun_us"] = py_loop(lambda: su.sun_position_almanac_gcrf(2461024.8), 20_000)
    figures["sun_erfa_epv00_us"] = py_loop(lambda: su.sun_position_erfa_gcrf(2461024.5, 0.3), 500)
    figures["sun_shadow_fraction_us"] = py_loop(lambda: su.shadow_fraction(r_night, S_SUN), 20_000)
    epoch = tm.Epoch.from_iso("2026-03-20T12:00:00Z")
    figures["time_epoch_jd_utc_us"] = py_loop(lambda: epoch.jd_utc(123_456_789), 5_000)
    figures["time_gps_week_tow_us"] = py_loop(lambda: tm.gps_week_tow(2461120.0), 5_000)
    return {k: round(v, 4) for k, v in figures.items()}


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k:36s} {v}")
