"""Physical and reference constants of the truth plant, each with its source.

This module owns every number of nature or convention the plant uses (Earth's
gravity parameters and shape, its rotation rate, the zonal harmonics used by the
seed-thesis-style orbit model, the Sun and eclipse radii, the astronomical unit,
solar flux, and the GPS time reference). Nothing else in ``plant/`` writes such a
number literally; it imports it from here. Units are SI (m, s, kg, rad, W).

Which Earth is used where:
- Gravity (point mass, zonal J2..J6, full spherical harmonics) uses
  ``GM_EARTH_M3PS2`` = 3.986004415e14 m^3/s^2 and ``R_EQ_EGM96_M`` = 6378136.3 m,
  the reference values shared by EGM96 and JGM-3 (and by seed thesis 000, App.
  B5.1). The JGM-3 coefficients shipped in ``plant/environment/data/`` are scaled to
  exactly these, so they must go together. WGS-84's GM (3.986004418e14, which
  includes the atmosphere) is kept as ``GM_WGS84_M3PS2`` for reference only.
- Geometry (geodetic latitude/longitude/height, ellipsoid) uses WGS-84
  ``R_EQ_WGS84_M`` and ``F_WGS84``.
- The Earth's mean rotation rate ``OMEGA_EARTH_RADPS`` (WGS-84) is for co-rotating
  atmosphere and similar uses; the GCRF<->ITRF rotation itself comes from the Earth
  rotation angle (IAU 2000) in ``plant.environment.frames``.
"""

from __future__ import annotations

import numpy as np

# --- Earth gravity (EGM96: Lemoine et al. 1998, NASA/TP-1998-206861; JGM-3: Tapley et al. 1996)
GM_EARTH_M3PS2 = 3.986004415e14      # geocentric gravitational constant of EGM96 / JGM-3
R_EQ_EGM96_M = 6378136.3             # reference radius the EGM96 / JGM-3 coefficients are scaled to
GM_WGS84_M3PS2 = 3.986004418e14      # WGS-84 value (NIMA TR8350.2 Table 3.1), reference only

# Unnormalised zonal harmonics J_n = -C_n0 = -sqrt(2n+1) * Cbar_n0 from the EGM96
# tide-free normalised Cbar_n0 (Lemoine et al. 1998), the values seed extract 000 §2.2
# recommends for seed thesis 000's J2-J6 model. Index n holds J_n; J0 = J1 = 0 (unused).
# The shipped JGM-3 field (data/) agrees with these to 1e-8 (J2) ... 1e-3 (J5, J6).
J_ZONAL_EGM96 = np.array([
    0.0,
    0.0,
    1.08262668e-3,    # J2
    -2.53265649e-6,   # J3
    -1.61962159e-6,   # J4
    -2.27296082e-7,   # J5
    5.40681239e-7,    # J6
])
J_ZONAL_EGM96.flags.writeable = False

# --- WGS-84 ellipsoid and rotation (NIMA TR8350.2, 3rd ed., Table 3.1)
R_EQ_WGS84_M = 6378137.0             # semi-major axis
F_WGS84 = 1.0 / 298.257223563        # flattening
E2_WGS84 = F_WGS84 * (2.0 - F_WGS84) # first eccentricity squared
R_POLAR_WGS84_M = R_EQ_WGS84_M * (1.0 - F_WGS84)
OMEGA_EARTH_RADPS = 7.292115e-5      # mean angular velocity of the Earth (WGS-84)

# --- Standard gravity (CGPM 1901, exact): for Isp <-> exhaust velocity
G0_MPS2 = 9.80665

# --- Astronomy (IAU 2012 Resolution B2 for the au; IAU 2015 Resolution B3 nominal radii)
AU_M = 149597870700.0                # astronomical unit, exact
C_LIGHT_MPS = 299792458.0            # speed of light, exact (SI)
R_SUN_M = 6.957e8                    # nominal solar radius (IAU 2015 B3), for the shadow cone
R_EARTH_SHADOW_M = R_EQ_WGS84_M      # Earth radius used for eclipse (spherical Earth, equatorial)
SOLAR_FLUX_1AU_WPM2 = 1361.0         # total solar irradiance at 1 au (Kopp & Lean 2011; IAU 2015 B3 nominal 1361 W/m^2)

# --- Third bodies (IAU 2015 Resolution B3 nominal GM of the Sun; the Moon's GM of the JPL
# planetary ephemeris DE430, Folkner et al. 2014, IPN PR 42-196, Table 8)
GM_SUN_M3PS2 = 1.3271244e20
GM_MOON_M3PS2 = 4.902800066e12

# --- Time
JD_J2000 = 2451545.0                 # J2000.0 epoch, Julian date (TT)
SECONDS_PER_DAY = 86400.0
DAYS_PER_JULIAN_CENTURY = 36525.0
# GPS time scale: origin 1980-01-06 00:00:00 UTC, when TAI - UTC = 19 s; GPS = TAI - 19 s
# (IS-GPS-200, §3.3.4 / §20.3.3.5.2.4). The origin as a Julian date in the GPS scale:
JD_GPS_EPOCH = 2444244.5
TAI_MINUS_GPS_S = 19.0
SECONDS_PER_WEEK = 604800.0
