"""The flight software's configuration: what the flight code knows about its vehicle.

Real flight software carries a configuration table written by the team that built
the spacecraft: the inertia it believes in, the wheel axes, where the sensors are
mounted and how noisy the data sheets say they are, the thruster's axis and range,
the gains, the mode sequence, the target orbit. `FswConfig` is that table. It is
plain data (JSON in, JSON out), so the bench can write it from a scenario and a
foreign flight software could read the same file; the flight software never looks
at the plant's objects.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

MODES = ("safe", "detumble", "sun_point", "nominal", "manoeuvre")
MODE_ID = {name: i for i, name in enumerate(MODES)}
# the orbit estimators firmware_sim.orbit.ukf.select_orbit_filter knows
ORBIT_FILTER_NAMES = ("ekf", "ukf")


@dataclass(frozen=True)
class BurnConfig:
    """One planned burn (seed 001's manoeuvres; along-track burns for a = f(t))."""

    duration_s: float
    thrust_N: float
    start_s: float | None = None            # sim time of the start, or
    true_latitude_deg: float | None = None  # centre of the burn at this argument of latitude
    not_before_s: float = 0.0
    direction: str = "along"                # along | anti | normal | antinormal
    kind: str = "along_track"               # raan | along_track | spinup

    def __post_init__(self):
        if self.direction not in ("along", "anti", "normal", "antinormal"):
            raise ValueError(f"burn direction {self.direction!r}: expected along, anti, normal or antinormal")
        if self.kind not in ("raan", "along_track", "spinup"):
            raise ValueError(f"burn kind {self.kind!r}: expected raan, along_track or spinup")
        if not (self.duration_s > 0 and self.thrust_N > 0):
            raise ValueError("burn duration_s and thrust_N must be positive")
        if (self.start_s is None) == (self.true_latitude_deg is None):
            raise ValueError("a burn has exactly one of start_s or true_latitude_deg")


@dataclass(frozen=True)
class FswConfig:
    # vehicle, as the flight team believes it
    mass_kg: float = 4.0
    inertia_kgm2: tuple = ((0.042, 0.0, 0.0), (0.0, 0.043, 0.0), (0.0, 0.0, 0.0066))
    drag_area_m2: float = 0.01
    drag_cd: float = 2.2
    wheel_axes_body: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    wheel_rotor_inertia_kgm2: float = 1.9e-5
    wheel_max_torque_Nm: float = 1.0e-3
    wheel_max_speed_radps: float = 650.0
    mtq_max_dipole_Am2: float = 0.2
    thruster_axis_body: tuple = (0.0, 0.0, 1.0)  # direction of the force on the spacecraft
    thruster_id: int = 0
    thrust_min_N: float = 6.0e-5
    thrust_max_N: float = 1.75e-4
    isp_s: float = 500.0                         # propellant book-keeping: dm = F dt / (Isp g0)
    thruster_position_body_m: tuple = (0.0, 0.0, -0.17025)  # thrust line, for the spin-up lever
    com_body_m: tuple = (0.0, 0.0, 0.0)          # centre of mass as the flight team believes it
    sun_axis_body: tuple = (0.0, 1.0, 0.0)       # solar-panel normal, for sun pointing
    # sensors (mounting and data-sheet noise)
    mag_q_sensor_body: tuple = (1.0, 0.0, 0.0, 0.0)
    mag_sigma_nT: float = 150.0
    gyro_q_sensor_body: tuple = (1.0, 0.0, 0.0, 0.0)
    gyro_arw_rad_sqrts: float = 5.0e-5
    gyro_rrw_rad_s1p5: float = 1.0e-7
    css_normals_body: tuple = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
    css_full_scale_counts: float = 3500.0        # counts at normal incidence, 1 au, full Sun
    css_sigma_rad: float = 0.035
    # the correlated part of the vector sensors' error (1 sigma: a magnetometer's residual
    # bias, scale and misalignment; a coarse Sun sensor's rectified dark-diode noise, gain
    # spread and albedo), slow against the filter's 10 Hz updates: the attitude filter
    # weights a sample as noise sigma^2 + sys^2 * att_sys_corr_s / dt, the white noise
    # that carries the same information over the error's correlation time (QUEST's
    # own weights stay the white sigmas)
    mag_sys_nT: float = 0.0
    css_sys_rad: float = 0.0
    att_sys_corr_s: float = 100.0
    fss_q_sensor_body: tuple = (1.0, 0.0, 0.0, 0.0)
    fss_sigma_rad: float = 0.0035
    gps_sigma_r_m: float = 12.35 / 3 ** 0.5
    gps_sigma_v_mps: float = 0.154 / 3 ** 0.5
    accel_sigma_mps2: float = 1.0e-5             # per-sample accelerometer noise (data sheet)
    accel_bias_sigma_mps2: float = 1.0e-5        # accelerometer bias uncertainty
    # which sensor groups are fitted (keys of the drivers): a fitted one that stays
    # silent past sensor_timeout_s is reported stale in FSW_HEALTH
    sensors_fitted: tuple = ("gps", "mag", "css", "gyro", "accel", "tach")
    # estimation and control
    ekf_q_sqrt_m_s1p5: float = 2.5e-4
    # zonal degree of the onboard gravity model (2 = J2 only, as the seed 001 world; 6 = J2-J6)
    orbit_zonal_degree: int = 6
    kp_Nm: float = 2.0e-4
    kd_Nms: float = 4.0e-3
    slew_rate_max_radps: float = 0.02
    bdot_gain_Am2s_per_T: float = 3.0e5
    dump_gain_per_s: float = 2.0e-3
    energy_gain: float = 8.0e5
    energy_gain_form: str = "normalised"
    # above the target energy the law asks for less than T_min: switch the thruster off
    # (False: hold T_min, as seed thesis 000 flies it: "clamped to T_min..T_max")
    energy_off_when_surplus: bool = True
    # +1: the nominal (velocity-aligned) attitude puts the thruster along +T̂ and the
    # energy controller raises the energy to the target; −1: along −T̂ (retrograde)
    # and it lowers the energy (seed 000 Phase I: deorbit at full thrust to the target)
    energy_direction: int = 1
    # who points the spacecraft: "onboard" (this computer's attitude estimation and
    # control) or "external" (a separate attitude unit holds the commanded pointing,
    # as seed thesis 000 assumes; this computer flies orbit determination and the
    # energy controller only, and thrusts without an attitude gate)
    adcs: str = "onboard"
    # the orbit estimator: "ekf" (compiled) or "ukf" (firmware_sim.orbit.ukf)
    orbit_filter: str = "ekf"
    # the phase ends on the flight software's own estimate: once the orbit estimate's
    # energy has reached the target (checked at the first cycle of each period of
    # end_check_period_s), it reports it and steps to the next mode of the sequence,
    # which stops the energy law's thrust (seed 000 Phase I: "the target altitude is attained")
    end_on_target_energy: bool = False
    end_check_period_s: float = 10.0
    # modes
    mode_sequence: tuple = ("detumble", "sun_point", "nominal")
    detumble_exit_rate_radps: float = 0.0087    # 0.5 deg/s
    sun_point_ok_rad: float = 0.0873            # 5 deg: Sun acquired, go on to the next mode
    hold_s: float = 60.0                        # a condition must hold this long to switch
    pointing_ok_rad: float = 0.1745             # 10 deg: thrust allowed within it
    sensor_timeout_s: float = 5.0
    # manoeuvres (seed thesis 001 §3): slew lead before a burn, the window after it
    # over which the orbit-change estimates keep improving, and the process noise of
    # the orbit EKF during a burn as a fraction of the commanded acceleration
    burn_lead_s: float = 150.0
    burn_pointing_ok_rad: float = 0.035         # 2 deg: a burn starts only with its axis this close
    thrust_est_window_s: float = 60.0
    burn_q_frac: float = 0.05
    # target orbit (a state on it, ECI; None: hold the energy of the first estimate)
    target_r_eci_m: tuple | None = None
    target_v_eci_mps: tuple | None = None
    burns: tuple = ()

    def __post_init__(self):
        if self.adcs not in ("onboard", "external"):
            raise ValueError(f"adcs must be 'onboard' or 'external', not {self.adcs!r}")
        if self.orbit_filter not in ORBIT_FILTER_NAMES:
            raise ValueError(f"orbit_filter {self.orbit_filter!r} is not one of {ORBIT_FILTER_NAMES}: "
                             "set fsw.orbit_filter to \"ekf\" or \"ukf\"")
        if self.end_on_target_energy and "nominal" in self.mode_sequence and \
                self.mode_sequence.index("nominal") + 1 >= len(self.mode_sequence):
            raise ValueError("end_on_target_energy: the mode sequence needs a mode after \"nominal\" to step to "
                             "when the target is reached (e.g. [\"nominal\", \"sun_point\"])")
        if not self.end_check_period_s > 0:
            raise ValueError(f"end_check_period_s must be > 0 s, not {self.end_check_period_s!r}")
        if self.energy_direction not in (1, -1):
            raise ValueError(f"energy_direction must be +1 or -1, not {self.energy_direction!r}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_dict(cls, data: dict) -> "FswConfig":
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"flight-software config: unknown keys {sorted(unknown)}")
        data = dict(data)
        if "burns" in data:
            data["burns"] = tuple(b if isinstance(b, BurnConfig) else BurnConfig(**b) for b in data["burns"])
        for k, v in list(data.items()):
            if isinstance(v, list):
                data[k] = _tuplify(v)
        return cls(**data)

    @classmethod
    def load(cls, path: str | Path) -> "FswConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))


def _tuplify(v):
    return tuple(_tuplify(x) for x in v) if isinstance(v, list) else v

