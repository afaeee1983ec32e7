"""Cost of the truth environment, part B: geomagnetic field, atmosphere, plate forces.

`run()` times, best of a few repeats: the WMM2025 / WMMHR2025 evaluators (one point
through the Python wrapper, the ECEF kernel inside compiled code, and per point in a
batch of 1000) against pygeomag's pure-Python call; NRLMSIS 2.1 through pymsis unbatched,
batched and through the 10 s cadence cache along a 1 s-sampled orbit (with the cache's
measured density error); the 1-D density kernels; and the 12-plate Sentman and SRP
kernels (wrapper and inside compiled code).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from plant.environment import atmosphere as at
from plant.environment import geomagnetic as gm
from plant.environment import plates as pl

AMU = 1.66053906660e-27


def _best_us(fn, n: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


@njit(cache=True)
def _loop_b_ecef(g_t, h_t, r_ref, r, out, n):
    for _ in range(n):
        gm.b_ecef_kernel(g_t, h_t, r_ref, r, out)


@njit(cache=True)
def _loop_aero(p_area, p_n, p_cp, p_two, p_acc, p_tw, v, rho, t, m, f, tau, n):
    for _ in range(n):
        pl.aero_force_torque_kernel(p_area, p_n, p_cp, p_two, p_acc, p_tw, v, rho, t, m, 0, f, tau)


@njit(cache=True)
def _loop_srp(p_area, p_n, p_cp, p_two, fa, fs, fd, sun, f, tau, n):
    for _ in range(n):
        pl.srp_force_torque_kernel(p_area, p_n, p_cp, p_two, fa, fs, fd, sun, 1361.0, 1.0, f, tau)


@njit(cache=True)
def _loop_rho_exp(h0, rho0, hs, n):
    acc = 0.0
    for i in range(n):
        acc += at.rho_exponential_kgpm3(200e3 + (i % 1000) * 100.0, h0, rho0, hs)
    return acc


def _time_compiled(fn, *args, n: int) -> float:
    fn(*args, 1)   # compile / load cache
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        fn(*args, n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def _cube_with_wings():
    """A 3U-like box (6 one-sided faces) plus 3 two-sided panels: 12 plates in all
    with the panels split in two."""
    normals = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    areas = [0.01, 0.01, 0.03, 0.03, 0.03, 0.03]
    cps = [[0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0], [0, -0.05, 0], [0, 0, 0.15], [0, 0, -0.15]]
    for k in range(6):
        normals.append([0, 0, 1])
        areas.append(0.015)
        cps.append([0.0, 0.1 + 0.1 * (k % 3), 0.1 * (k // 3)])
    return pl.make_plates(areas, normals, cps, two_sided=[False] * 6 + [True] * 6,
                          frac_absorbed=0.7, frac_specular=0.2, frac_diffuse=0.1)


def run() -> dict:
    out: dict = {}
    # --- geomagnetic
    wmm, wmmhr = gm.load_model("WMM2025"), gm.load_model("WMMHR2025")
    r_ecef = np.array([4.2e6, -3.1e6, 4.3e6])
    for name, spec, n in (("wmm2025", wmm, 2000), ("wmmhr2025", wmmhr, 100)):
        gm.field_ecef_nT(spec, r_ecef, 2026.0)
        out[f"{name}_us"] = _best_us(lambda: gm.field_ecef_nT(spec, r_ecef, 2026.0), n)
        g_t, h_t = gm.coefficients_at(spec, 2026.0)
        b = np.empty(3)
        out[f"{name}_kernel_us"] = _time_compiled(_loop_b_ecef, g_t, h_t, spec.r_ref_m, r_ecef, b,
                                                   n=20 * n)
        rng = np.random.default_rng(np.random.SeedSequence(1))
        lat, lon = rng.uniform(-89, 89, 1000), rng.uniform(-180, 180, 1000)
        h = rng.uniform(200e3, 800e3, 1000)
        out[f"{name}_batch_us_per_point"] = _best_us(
            lambda: gm.elements_geodetic(spec, lat, lon, h, 2026.0), 3 if name == "wmm2025" else 1) / 1000
    from pygeomag import GeoMag

    ref = GeoMag(coefficients_file=str(gm.cof_path("WMM2025")))
    out["pygeomag_wmm2025_us"] = _best_us(lambda: ref.calculate(glat=40.0, glon=20.0, alt=400.0, time=2026.0), 50)

    # --- atmosphere
    msis = at.MsisAtmosphere(150.0, 150.0, 15.0)
    at.evaluate(msis, 400e3, 10.0, 20.0, 2460800.5)
    out["msis_direct_us"] = _best_us(lambda: at.evaluate(msis, 400e3, 10.0, 20.0, 2460800.5), 300)
    n = 2000
    alt = np.full(n, 400e3)
    la, lo, jd = np.linspace(-50, 50, n), np.linspace(-180, 180, n), np.full(n, 2460800.5)
    out["msis_batch_us_per_point"] = _best_us(lambda: at.evaluate(msis, alt, la, lo, jd), 3) / n
    # cached path along a 1 s-sampled orbit at a 10 s cadence, and its error
    from tests.unit.test_env_atmosphere import _orbit_track

    t, lat, lon, h = _orbit_track(n=2000)
    jd = 2460800.5 + t / 86400.0
    direct = at.evaluate(msis, h, lat, lon, jd).rho_kgpm3
    state = at.MsisCadenceState(cadence_s=10.0)
    t0 = time.perf_counter()
    rho = np.array([at.msis_cached(msis, state, t[i], jd[i], lat[i], lon[i], h[i]).rho_kgpm3
                    for i in range(t.size)])
    out["msis_cached_us"] = (time.perf_counter() - t0) / t.size * 1e6
    err = rho / direct - 1.0
    out["msis_cached_10s_max_err_pct"] = float(np.max(np.abs(err)) * 100)
    out["msis_cached_10s_rms_err_pct"] = float(np.sqrt(np.mean(err**2)) * 100)
    v = at.vallado_exponential()
    out["rho_exponential_kernel_us"] = _time_compiled(_loop_rho_exp, v.h0_m, v.rho0_kgpm3,
                                                      v.scale_height_m, n=200000)

    # --- plates
    p = _cube_with_wings()
    v_body = np.array([7500.0, 200.0, -300.0])
    args = (v_body, 3e-11, 900.0, 16.0 * AMU)
    pl.aero_forces(p, *args)
    out["plates_12_us"] = _best_us(lambda: pl.aero_forces(p, *args), 2000)
    f, tau = np.empty(3), np.empty(3)
    out["plates_12_numba_us"] = _time_compiled(
        _loop_aero, p.area_m2, p.normal_body, p.cp_body_m, p.two_sided, p.accommodation,
        p.wall_temp_K, v_body, 3e-11, 900.0, 16.0 * AMU, f, tau, n=20000)
    sun = np.array([0.6, 0.0, 0.8])
    pl.srp_forces(p, sun, 1361.0)
    out["srp_12_us"] = _best_us(lambda: pl.srp_forces(p, sun, 1361.0), 2000)
    out["srp_12_numba_us"] = _time_compiled(
        _loop_srp, p.area_m2, p.normal_body, p.cp_body_m, p.two_sided, p.frac_absorbed,
        p.frac_specular, p.frac_diffuse, sun, f, tau, n=20000)
    return {k: round(float(val), 4) for k, val in out.items()}


if __name__ == "__main__":
    for k, val in run().items():
        print(f"{k}: {val}")
