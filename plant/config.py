"""What the plant is configured with: the environment models it uses and how often
their slow parts are refreshed (`EnvironmentConfig`), and the atmosphere spec each
choice stands for.

The scenario's `[environment]` section maps onto `EnvironmentConfig`
(bench.run.build.environment_of); the plant writes the choices into its parameter
block as the switches the compiled kernels read.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.environment import atmosphere


@dataclass(frozen=True)
class EnvironmentConfig:
    """Which environment models the plant uses, and how often slow parts are refreshed."""

    gravity: str = "zonal"             # "pointmass" | "zonal" | "sh"
    zonal_degree: int = 6
    sh_degree: int = 20
    pole_frame: str = "true"           # "true": zonal terms about the CIP; "eci": about GCRF z (seed theses)
    atmosphere: str = "msis"           # "msis" | "exponential" | "table" | "seed002" | "none"
    atmosphere_table: str | None = None
    altitude: str = "geodetic"         # altitude fed to the 1-D models: "geodetic" | "spherical"
    f107_sfu: float = 150.0
    f107a_sfu: float = 150.0
    ap: float = 15.0
    msis_version: float = 2.1          # pymsis: 2.1, 2.0 or 0 (NRLMSISE-00, evaluated through Python)
    magnetic_model: str = "WMM2025"    # "WMM2025" | "WMMHR2025" | "none" (no field, B = 0)
    srp: bool = True
    eclipse: str = "conical"           # "conical" | "cylindrical" | "none"
    lift: bool = True
    gravity_gradient: bool = True
    magnetic_torque: bool = True
    density_cadence_s: float = 10.0    # density + scale height refresh; between refreshes rho(h) is extrapolated
    field_cadence_s: float = 0.0       # 0: every tick
    frames_cadence_s: float = 60.0     # precession-nutation grid
    plate_stage_expansion: bool = True  # later RK4 stages: plate erf/exp by Taylor from the first (< 1e-8)
    third_body: bool = False           # Sun and Moon point-mass gravity (plant.environment.third_body)
    third_body_cadence_s: float = 3600.0  # their ERFA states on this grid, cubic Hermite in between



GRAVITY_MODELS = {"pointmass": 0, "zonal": 1, "sh": 2}
ECLIPSE_MODELS = {"none": 0, "conical": 1, "cylindrical": 2}


def atmosphere_spec(env: EnvironmentConfig):
    if env.atmosphere == "msis":
        return atmosphere.MsisAtmosphere(f107_sfu=env.f107_sfu, f107a_sfu=env.f107a_sfu, ap=env.ap,
                                         version=float(env.msis_version))
    if env.atmosphere == "exponential":
        return atmosphere.vallado_exponential()
    if env.atmosphere == "seed002":
        return atmosphere.seed002_exponential()
    if env.atmosphere == "table":
        return (atmosphere.load_table_csv(env.atmosphere_table) if env.atmosphere_table
                else atmosphere.seed000_table())
    if env.atmosphere == "none":
        return None
    raise ValueError(f"environment.atmosphere: unknown model {env.atmosphere!r} "
                     "(expected msis, exponential, table, seed002 or none)")


def atmosphere_values(spec) -> int:
    """Block values the compiled density refresh needs for a 1-D model's table."""
    if isinstance(spec, atmosphere.ExponentialAtmosphere):
        return 3 * len(spec.h0_m)
    if isinstance(spec, atmosphere.TableAtmosphere):
        return 2 * len(spec.h_m)
    return 0
