"""Onboard models of the flight software (simpler than the plant's truth, as in
real flight code): time scales, Earth orientation, Sun ephemeris and shadow,
and the WMM geomagnetic field."""
from firmware_sim.onboard.time import (gps_seconds, gps_minus_utc_s, jd_utc_from_gps,
                                       jd_tt_from_gps, julian_date, decimal_year)
from firmware_sim.onboard.frames import ecef_to_eci_matrix, ecef_to_eci, eci_to_ecef, gps_fix_to_eci
from firmware_sim.onboard.sun import sun_position_eci_m, sun_direction_from_sat, in_shadow
from firmware_sim.onboard.wmm import (WmmModel, load_wmm, field_ecef_nT, field_eci_nT,
                                      ecef_to_ned_matrix)

__all__ = ["gps_seconds", "gps_minus_utc_s", "jd_utc_from_gps", "jd_tt_from_gps",
           "julian_date", "decimal_year", "ecef_to_eci_matrix", "ecef_to_eci",
           "eci_to_ecef", "gps_fix_to_eci", "sun_position_eci_m", "sun_direction_from_sat", "in_shadow",
           "WmmModel", "load_wmm", "field_ecef_nT", "field_eci_nT", "ecef_to_ned_matrix"]
