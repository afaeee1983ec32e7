"""`cubesat-bench env …`: print what the bench's truth models believe, as JSON.

A user checks a model value here before trusting a run: the geomagnetic field at a
place and date (NOAA's conventions: geodetic latitude, height above the WGS-84
ellipsoid, X north, Y east, Z down), the atmosphere's density, the Sun and the
shadow, and the GCRF/ITRF frames at an instant.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from plant.environment import atmosphere, frames, geomagnetic, sun
from plant.environment.time import Epoch


class QueryError(ValueError):
    """A bad argument: the message names it and says what is expected."""


def _check_range(name: str, value: float, lo: float, hi: float, unit: str) -> None:
    if not (lo <= value <= hi) or not math.isfinite(value):
        raise QueryError(f"{name}: {value} is out of range; expected {lo} to {hi} {unit}")


def _epoch(text: str) -> Epoch:
    try:
        return Epoch.from_iso(text)
    except Exception as err:  # noqa: BLE001 - any parse failure is the user's input
        raise QueryError(f"--utc: cannot read {text!r} as an ISO 8601 UTC time "
                         f"(e.g. 2025-06-01T12:00:00Z): {err}") from None


def field(args) -> dict:
    _check_range("--lat", args.lat, -90.0, 90.0, "deg")
    _check_range("--lon", args.lon, -360.0, 360.0, "deg")
    _check_range("--height-km", args.height_km, -1.0, 1900.0, "km (WMM is valid from -1 to 850 km; "
                 "the bench extrapolates to 1900 km)")
    spec = geomagnetic.load_model(args.model)
    if not (spec.valid_from_year <= args.date < spec.valid_to_year):
        raise QueryError(f"--date: {args.date} is outside {args.model}'s validity "
                         f"[{spec.valid_from_year}, {spec.valid_to_year}) (decimal year)")
    e = geomagnetic.elements_geodetic(spec, args.lat, args.lon, args.height_km * 1000.0, args.date)
    return {
        "model": args.model, "lat_deg": args.lat, "lon_deg": args.lon, "height_km": args.height_km,
        "date_decimal_year": args.date,
        "X_nT": float(e.x_nT), "Y_nT": float(e.y_nT), "Z_nT": float(e.z_nT), "H_nT": float(e.h_nT),
        "F_nT": float(e.f_nT), "I_deg": float(e.incl_deg), "D_deg": float(e.decl_deg),
        "Xdot_nTpyr": float(e.x_dot_nTpyr), "Ydot_nTpyr": float(e.y_dot_nTpyr),
        "Zdot_nTpyr": float(e.z_dot_nTpyr), "Fdot_nTpyr": float(e.f_dot_nTpyr),
    }


def density(args) -> dict:
    _check_range("--lat", args.lat, -90.0, 90.0, "deg")
    _check_range("--height-km", args.height_km, 0.0, 1000.0, "km")
    ep = _epoch(args.utc)
    if args.model == "msis":
        spec = atmosphere.MsisAtmosphere(f107_sfu=args.f107, f107a_sfu=args.f107a, ap=args.ap)
    elif args.model == "exponential":
        spec = atmosphere.vallado_exponential()
    elif args.model == "seed002":
        spec = atmosphere.seed002_exponential()
    else:
        spec = atmosphere.seed000_table()
    s = atmosphere.evaluate(spec, args.height_km * 1000.0, args.lat, args.lon, ep.epoch_jd_utc)
    out = {"model": args.model, "utc": args.utc, "lat_deg": args.lat, "lon_deg": args.lon,
           "height_km": args.height_km, "rho_kgpm3": float(s.rho_kgpm3)}
    if np.isfinite(s.temp_K):
        out["temperature_K"] = float(s.temp_K)
    if np.isfinite(s.mean_mass_kg):
        out["mean_molecular_mass_kg"] = float(s.mean_mass_kg)
    if args.model == "msis":
        out.update({"f107_sfu": args.f107, "f107a_sfu": args.f107a, "ap": args.ap})
    return out


def _position(args) -> np.ndarray | None:
    if args.r_eci_km is None:
        return None
    r = np.asarray(args.r_eci_km, float) * 1000.0
    if np.linalg.norm(r) < 6.0e6:
        raise QueryError("--r-eci-km: the position is inside the Earth (|r| < 6000 km)")
    return r


def sun_query(args) -> dict:
    ep = _epoch(args.utc)
    jd = ep.epoch_jd_utc
    r_sun = sun.sun_position_almanac_gcrf(jd)
    out = {"utc": args.utc, "sun_gcrf_m": r_sun.tolist(),
           "sun_gcrf_unit": (r_sun / np.linalg.norm(r_sun)).tolist(),
           "distance_au": float(np.linalg.norm(r_sun) / 149597870700.0)}
    r = _position(args)
    if r is not None:
        out["r_eci_m"] = r.tolist()
        out["solar_flux_Wpm2"] = float(sun.solar_flux(r, r_sun))
        out["sun_fraction_conical"] = float(sun.shadow_fraction(r, r_sun, "conical"))
        out["sun_fraction_cylindrical"] = float(sun.shadow_fraction(r, r_sun, "cylindrical"))
    return out


def frames_query(args) -> dict:
    ep = _epoch(args.utc)
    R, Rdot = frames.gcrf_to_itrf(ep.jd1_utc, ep.jd2_utc)
    out = {"utc": args.utc, "R_itrf_gcrf": R.tolist(),
           "earth_rotation_angle_deg": math.degrees(frames.earth_rotation_angle(ep.jd1_utc, ep.jd2_utc)),
           "assumptions": "IAU 2006/2000A via ERFA c2i06a, UT1 = UTC, polar motion neglected"}
    r = _position(args)
    if r is not None:
        r_itrf = R @ r
        llh = frames.ecef_to_geodetic(r_itrf)
        out.update({"r_eci_m": r.tolist(), "r_itrf_m": r_itrf.tolist(),
                    "lat_deg": math.degrees(llh[0]), "lon_deg": math.degrees(llh[1]),
                    "height_km": llh[2] / 1000.0})
    return out


def add_parser(sub) -> None:
    p = sub.add_parser("env", help="print the truth environment models' values as JSON")
    q = p.add_subparsers(dest="what", required=True)
    f = q.add_parser("field", help="geomagnetic field (WMM) at a geodetic point and date")
    f.add_argument("--lat", type=float, required=True, help="geodetic latitude, deg")
    f.add_argument("--lon", type=float, required=True, help="longitude, deg east")
    f.add_argument("--height-km", type=float, required=True, help="height above the WGS-84 ellipsoid, km")
    f.add_argument("--date", type=float, required=True, help="decimal year, e.g. 2026.5")
    f.add_argument("--model", default="WMM2025", choices=["WMM2025", "WMMHR2025"])
    f.set_defaults(query=field)
    d = q.add_parser("density", help="atmospheric density at a geodetic point and time")
    d.add_argument("--lat", type=float, required=True)
    d.add_argument("--lon", type=float, required=True)
    d.add_argument("--height-km", type=float, required=True)
    d.add_argument("--utc", required=True, help="ISO 8601 UTC, e.g. 2025-06-01T12:00:00Z")
    d.add_argument("--model", default="msis", choices=["msis", "exponential", "table", "seed002"])
    d.add_argument("--f107", type=float, default=150.0, help="previous day's F10.7, sfu")
    d.add_argument("--f107a", type=float, default=150.0, help="81-day mean F10.7, sfu")
    d.add_argument("--ap", type=float, default=15.0, help="daily Ap")
    d.set_defaults(query=density)
    s = q.add_parser("sun", help="Sun position, flux and shadow")
    s.add_argument("--utc", required=True)
    s.add_argument("--r-eci-km", type=float, nargs=3, metavar=("X", "Y", "Z"))
    s.set_defaults(query=sun_query)
    fr = q.add_parser("frames", help="GCRF -> ITRF rotation and a position's geodetic coordinates")
    fr.add_argument("--utc", required=True)
    fr.add_argument("--r-eci-km", type=float, nargs=3, metavar=("X", "Y", "Z"))
    fr.set_defaults(query=frames_query)


def run(args) -> int:
    try:
        print(json.dumps(args.query(args), indent=2))
    except (QueryError, ValueError) as err:
        print(f"cubesat-bench env {args.what}: {err}", file=sys.stderr)
        return 2
    return 0

