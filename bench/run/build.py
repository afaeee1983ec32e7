"""From a validated scenario to the objects of a run: plant, sensor and actuator suites, flight-software config.

The bench is the only place that sees both sides: it builds the truth plant, the
sensor emulators and the actuator devices from the scenario and the spacecraft file,
and writes the flight software's own configuration table (`FswConfig`), the way a
flight team would fill it from the vehicle's data sheets. The vehicle and sensor values
of that table come from the flight software's knowledge (`knowledge_of`: the scenario's
[fsw.knowledge], each key it leaves out from the nominal spacecraft and the sensors'
data sheets), so a campaign can disperse the truth and the knowledge apart. The flight
software gets nothing else.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from bench.scenario import Scenario
from firmware_sim.config import MODE_ID, BurnConfig, FswConfig
from plant import forces as plant_forces
from plant.constants import GM_EARTH_M3PS2
from plant.environment.time import Epoch
from plant.plant import EnvironmentConfig, Plant, quat_from_matrix, velocity_pointing_matrix
from plant.spacecraft import SpacecraftSpec, load_spacecraft
from protocols.can_codec import CanCodec
from sensors.actuator_suite import ActuatorSuite
from sensors.params import resolve_params
from sensors.suite import SensorSuite

SENSOR_TYPES = ("gps", "mag", "css", "fss", "imu", "tach")


def elements_to_rv(a_m, e, i, raan, argp, nu, mu=GM_EARTH_M3PS2):
    """Keplerian elements (rad) to a GCRF state (Vallado 4th ed., Algorithm 10)."""
    p = a_m * (1.0 - e * e)
    r_pqw = p / (1.0 + e * math.cos(nu)) * np.array([math.cos(nu), math.sin(nu), 0.0])
    v_pqw = math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    cO, sO, ci, si, cw, sw = (math.cos(raan), math.sin(raan), math.cos(i), math.sin(i),
                              math.cos(argp), math.sin(argp))
    Q = np.array([[cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
                  [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
                  [sw * si, cw * si, ci]])
    return Q @ r_pqw, Q @ v_pqw


def initial_state(scn: Scenario) -> tuple[np.ndarray, np.ndarray]:
    o = scn.orbit
    if o.is_cartesian:
        return np.asarray(o.r_eci_m, float), np.asarray(o.v_eci_mps, float)
    el = o.elements()
    return elements_to_rv(el.a_m, el.e, el.i_rad, el.raan_rad, el.argp_rad, el.nu_rad)


def spacecraft_of(scn: Scenario) -> SpacecraftSpec:
    spec = load_spacecraft(scn.spacecraft.file, scn.spacecraft.overrides or None)
    th = scn.actuators.thruster
    if spec.thrusters and (th.thrust_noise_frac is not None or th.misalignment_deg is not None
                           or th.position_m is not None):
        data = spec.model_dump()
        for t in data["thrusters"]:
            if th.thrust_noise_frac is not None:
                t["noise_frac"] = th.thrust_noise_frac
            if th.misalignment_deg is not None:
                t["misalignment_deg"] = th.misalignment_deg
            if th.position_m is not None:
                t["position_m"] = list(th.position_m)
        spec = type(spec).model_validate(data)
    return spec


def environment_of(scn: Scenario) -> EnvironmentConfig:
    e = scn.environment
    return EnvironmentConfig(gravity=e.gravity, zonal_degree=e.zonal_degree, sh_degree=e.sh_degree,
                             pole_frame=e.pole_frame, atmosphere=e.atmosphere,
                             atmosphere_table=e.atmosphere_table, altitude=e.altitude,
                             f107_sfu=e.f107_sfu, f107a_sfu=e.f107a_sfu, ap=e.ap, msis_version=e.msis_version,
                             magnetic_model=e.magnetic_model, srp=e.srp, eclipse=e.eclipse, lift=e.lift,
                             third_body=e.third_body)


def pointing_error_quat(rsw_deg) -> np.ndarray | None:
    """The orbit fidelity's pointing error (flown body -> commanded body) from the
    scenario's rotation vector [R, S, W] (deg).

    The commanded (velocity-aligned) body axes are x = W (orbit normal), y = T x W
    (radial R for a circular orbit), z = T (along-track S), so the vector's body
    components are (W, R, S). A rotation of -alpha about W pitches the nose up by
    alpha: a wing lying in the flow at zero error then meets it at angle of attack
    alpha (seed thesis 002); alpha about R is seed thesis 001's yaw error."""
    phi_r, phi_s, phi_w = (math.radians(float(c)) for c in rsw_deg)
    axis_body = np.array([phi_w, phi_r, phi_s])
    angle = float(np.linalg.norm(axis_body))
    if angle == 0.0:
        return None
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis_body / angle])


def _apply_model_options(plant: Plant, scn: Scenario) -> None:
    """Environment options of the scenario that EnvironmentConfig does not carry yet,
    set in the plant's parameter block right after it is built.

    - corotating_atmosphere = false: the wind is the inertial velocity (the Earth rate
      in the block feeds only the relative wind when gravity is not "sh"; the schema
      refuses the combination);
    - hyperthermal = true: the 1-D atmosphere reports a gas temperature of 0 K, which
      the plate kernel takes as the limit s -> inf (plant.environment.plates._speed_ratio).
    """
    e = scn.environment
    if not e.corotating_atmosphere:
        plant.P[plant_forces.OMEGA_E] = 0.0
    if e.hyperthermal:
        plant.atmosphere = replace(plant.atmosphere, temp_K=0.0)
        plant.P[plant_forces.T_ATM] = 0.0


def tick_us_of(scn: Scenario) -> int:
    return int(round(1e6 / scn.run.tick_hz))


def build_plant(scn: Scenario, spec: SpacecraftSpec | None = None) -> Plant:
    spec = spec or spacecraft_of(scn)
    r0, v0 = initial_state(scn)
    att = scn.attitude
    q0 = att.q_ib_unit
    if q0 is None:  # aligned start: velocity (default), nadir, sun handled by the flight software
        q0 = quat_from_matrix(velocity_pointing_matrix(r0, v0))
    plant = Plant(spec, environment_of(scn), Epoch.from_iso(scn.epoch.utc), r0, v0, q_ib=q0,
                  w_body_radps=np.radians(att.w_body_degps), tick_us=tick_us_of(scn),
                  fidelity=scn.run.fidelity, seed=scn.run.seed,
                  pointing_error_q=pointing_error_quat(att.pointing_error_rsw_deg))
    _apply_model_options(plant, scn)
    return plant


def sensor_config(scn: Scenario, spec: SpacecraftSpec) -> list[dict]:
    """The sensor suite's configuration: one entry per fitted device."""
    entries = []
    for name, dev in scn.sensors.devices().items():
        if not dev.enabled:
            continue
        entry = {"type": name, "name": name}
        if dev.params is not None:
            entry["params"] = dev.params
        overrides = dict(dev.overrides)
        if name == "tach":
            overrides.setdefault("n_wheels", len(spec.wheels))
        if overrides:
            entry["overrides"] = overrides
        for key in ("rate_hz", "latency_ticks", "dropout_frac"):
            value = getattr(dev, key)
            if value is not None:
                entry[key] = value
        entries.append(entry)
    return entries


def build_sensors(scn: Scenario, spec: SpacecraftSpec) -> SensorSuite:
    return SensorSuite(sensor_config(scn, spec), scn.run.seed, tick_us_of(scn))


def build_actuators(spec: SpacecraftSpec, plant: Plant, sensors: SensorSuite | None, codec: CanCodec,
                    options: dict | None = None) -> ActuatorSuite:
    """The actuator devices (wheel drive, thruster unit, magnetorquer driver) of the
    spacecraft, driving `plant`; every magnetometer of `sensors` hears the rods' dipole.
    `options`: per device name, ``latency_ticks`` / ``watchdog_s`` (defaults 0 and 1 s)."""
    return ActuatorSuite.from_spec(spec, plant, codec, plant.tick_us, sensors=sensors, options=options)


# fsw.gains key -> (FswConfig field, conversion): the one table of what a scenario's gains
# set (bench.scenario checks their ranges; a campaign reads them back through it)
GAIN_FIELDS = {
    "attitude.kp": ("kp_Nm", float), "attitude.kd": ("kd_Nms", float),
    "energy.c": ("energy_gain", float), "energy.off_when_surplus": ("energy_off_when_surplus", bool),
    "energy.direction": ("energy_direction", lambda v: 1 if float(v) > 0 else -1),
    "ekf.q_sqrt": ("ekf_q_sqrt_m_s1p5", float), "ekf.zonal_degree": ("orbit_zonal_degree", int),
    "ekf.burn_q_frac": ("burn_q_frac", float),
}


# [fsw.knowledge] keys (bench.scenario.Knowledge): the FswConfig fields of the same names
KNOWLEDGE_KEYS = ("mass_kg", "inertia_kgm2", "com_body_m", "drag_area_m2", "drag_cd", "thruster_axis_body",
                  "thruster_position_body_m", "thrust_min_N", "thrust_max_N", "isp_s", "mag_sigma_nT",
                  "mag_sys_nT", "css_sigma_rad", "css_sys_rad", "fss_sigma_rad", "gps_sigma_r_m", "gps_sigma_v_mps", "gyro_arw_rad_sqrts",
                  "gyro_rrw_rad_s1p5", "accel_sigma_mps2", "accel_bias_sigma_mps2")


def css_systematic_rad(css: dict) -> float:
    """The coarse Sun sensors' correlated direction error (1 sigma, rad per axis) from
    their data sheet: a dark diode reads its noise clipped at zero (a photodiode current
    cannot go negative), whose mean sigma/sqrt(2 pi) counts biases the axis it shares
    with a lit one; the gain spread (1 sigma of the diodes' scale errors over sqrt 2,
    the two diodes of an axis); the Earth's albedo on the nadir-facing diodes (up to
    albedo (R_E/r)^2 of full scale: taken at 400 km, half of it as the 1 sigma)."""
    g = float(css.get("full_scale_counts", 3500.0))
    dark = float(css.get("noise_counts", 0.0)) / math.sqrt(2.0 * math.pi) / g
    scale = np.asarray(css.get("scale", 0.0), float).ravel()
    gain = float(np.sqrt(np.mean(scale * scale))) / math.sqrt(2.0) if scale.size else 0.0
    albedo = 0.5 * float(css.get("albedo", 0.0)) * (6378.137 / 6778.137) ** 2
    return math.sqrt(dark ** 2 + gain ** 2 + albedo ** 2)


def nominal_knowledge(scn: Scenario, spec: SpacecraftSpec) -> dict:
    """What a flight team would write from the vehicle's nominal description: the
    spacecraft spec's mass properties and thruster, the fitted sensors' data-sheet noise
    (the configuration's defaults where the scenario fits no such part). Plain floats
    and lists, keyed as KNOWLEDGE_KEYS."""
    m, com, inertia = spec.mass_properties()
    th = spec.thrusters[0] if spec.thrusters else None
    defaults = FswConfig()
    out = {k: getattr(defaults, k) for k in KNOWLEDGE_KEYS}
    out.update(mass_kg=m, inertia_kgm2=inertia.tolist(), com_body_m=[float(x) for x in com],
               thruster_axis_body=list(th.direction) if th else [0.0, 0.0, 1.0],
               thrust_min_N=th.thrust_min_N if th else 0.0, thrust_max_N=th.thrust_max_N if th else 0.0,
               isp_s=th.isp_s if th else 500.0,
               thruster_position_body_m=list(th.position_m) if th else [0.0, 0.0, 0.0])
    mag = _params(scn, "mag")
    if mag is not None:
        # the flight team's error budget: noise, uncalibrated bias, scale and
        # misalignment at a typical LEO field of 45 000 nT, root-sum-squared
        b_typ = 45000.0
        bias = np.asarray(mag.get("bias_nT", (0.0, 0.0, 0.0)), float)
        mis = np.asarray(mag.get("misalignment_rad", (0.0, 0.0, 0.0)), float)
        sys2 = (float(bias @ bias) / 3.0 + (float(mag.get("scale", 0.0)) * b_typ) ** 2
                + float(mis @ mis) / 3.0 * b_typ ** 2)
        budget = math.sqrt(float(mag.get("noise_nT", 150.0)) ** 2 + sys2)
        out["mag_sigma_nT"] = max(budget, 50.0)
        out["mag_sys_nT"] = math.sqrt(sys2)   # fixed in the body: correlated over the orbit
    css = _params(scn, "css")
    if css is not None and "noise_counts" in css:
        g = float(css.get("full_scale_counts", 3500.0))
        out["css_sigma_rad"] = max(float(css["noise_counts"]) / g, 0.01)
    if css is not None:
        out["css_sys_rad"] = css_systematic_rad(css)
    fss = _params(scn, "fss")
    if fss is not None and "noise_rad" in fss:
        out["fss_sigma_rad"] = max(float(fss["noise_rad"]), 1e-4)
    gps = _params(scn, "gps")
    if gps is not None:
        out["gps_sigma_r_m"] = max(float(gps.get("pos_noise_m", 7.13)), 0.5)
        out["gps_sigma_v_mps"] = max(float(gps.get("vel_noise_mps", 0.089)), 0.005)
    imu = _params(scn, "imu")
    if imu is not None:
        out["gyro_arw_rad_sqrts"] = max(float(imu.get("gyro_arw_rad_per_sqrt_s", 5e-5)), 1e-6)
        # the data sheet's bias instability as a first-order Gauss-Markov bias of correlation
        # time tau: over tau it wanders like a random walk of density sigma_b^2 * 2 / tau
        b_inst, tau = float(imu.get("gyro_bias_instability_radps", 0.0)), float(imu.get("gyro_bias_corr_time_s", 0.0))
        if b_inst > 0.0 and tau > 0.0:
            out["gyro_rrw_rad_s1p5"] = max(b_inst * math.sqrt(2.0 / tau), out["gyro_rrw_rad_s1p5"])
        # white noise per sample: velocity random walk times the square root of the sample rate
        vrw = float(imu.get("accel_vrw_mps_per_sqrt_s", 1e-5))
        out["accel_sigma_mps2"] = max(vrw * math.sqrt(float(imu.get("rate_hz", 10.0))), 1e-7)
        out["accel_bias_sigma_mps2"] = max(float(imu.get("accel_bias_instability_mps2", 1e-5)), 1e-7)
    return {k: _plain_value(v) for k, v in out.items()}


def knowledge_of(scn: Scenario, spec: SpacecraftSpec) -> dict:
    """The flight software's knowledge of its vehicle: [fsw.knowledge] as the scenario
    gives it, every key it leaves out from `nominal_knowledge`."""
    return {**nominal_knowledge(scn, spec), **scn.fsw.knowledge.given()}


def _plain_value(v):
    if isinstance(v, (list, tuple)):
        return [_plain_value(x) for x in v]
    return float(v) if isinstance(v, (float, np.floating)) else v


def _tuples(v):
    return tuple(_tuples(x) for x in v) if isinstance(v, (list, tuple)) else v


def fsw_config(scn: Scenario, spec: SpacecraftSpec, suite: SensorSuite) -> FswConfig:
    """The flight software's configuration table, as a flight team would write it: the
    vehicle and sensor values from its knowledge (`knowledge_of`, never the truth
    directly), the wheels and magnetorquers from the spec, and the scenario's plan."""
    css = _params(scn, "css")
    cfg = FswConfig(
        wheel_axes_body=tuple(tuple(w.axis) for w in spec.wheels),
        wheel_rotor_inertia_kgm2=spec.wheels[0].rotor_inertia_kgm2 if spec.wheels else 1e-5,
        wheel_max_torque_Nm=min((w.max_torque_Nm for w in spec.wheels), default=1e-3),
        wheel_max_speed_radps=min((w.max_speed_radps for w in spec.wheels), default=600.0),
        mtq_max_dipole_Am2=min(spec.magnetorquers.max_dipole_Am2) if spec.magnetorquers else 0.0,
        sensors_fitted=_sensors_fitted(scn),
        mode_sequence=tuple(scn.fsw.mode_sequence),
        adcs=scn.fsw.adcs,
        orbit_filter=scn.fsw.orbit_filter,
        end_on_target_energy=scn.fsw.end_on_target_energy,
        burns=tuple(BurnConfig(**b.model_dump()) for b in scn.fsw.burns),
    )
    updates: dict = {k: _tuples(v) for k, v in knowledge_of(scn, spec).items()}
    if css is not None and "full_scale_counts" in css:
        updates["css_full_scale_counts"] = float(css["full_scale_counts"])
    for group, table in scn.fsw.gains.items():
        for key, value in table.items():
            field, convert = GAIN_FIELDS[f"{group}.{key}"]
            updates[field] = convert(value)
    if scn.fsw.target is not None:
        t = scn.fsw.target
        inc = t.inclination_deg if t.inclination_deg is not None else (scn.orbit.inclination_deg or 0.0)
        r_t, v_t = elements_to_rv(t.a_m, t.e, math.radians(inc), math.radians(t.raan_deg), math.radians(t.argp_deg),
                                  math.radians(t.true_anomaly_deg))
        updates["target_r_eci_m"], updates["target_v_eci_mps"] = tuple(r_t), tuple(v_t)
    else:
        r0, v0 = initial_state(scn)
        updates["target_r_eci_m"], updates["target_v_eci_mps"] = tuple(r0), tuple(v0)
    return replace(cfg, **updates)


def _sensors_fitted(scn: Scenario) -> tuple:
    """The flight software's driver keys of the fitted sensors (the IMU is gyro + accel)."""
    keys = {"gps": ("gps",), "mag": ("mag",), "css": ("css",), "fss": ("fss",), "imu": ("gyro", "accel"),
            "tach": ("tach",)}
    devices = scn.sensors.devices()
    return tuple(k for name in SENSOR_TYPES if devices[name].enabled for k in keys[name])


def _params(scn: Scenario, device: str) -> dict | None:
    dev = scn.sensors.devices()[device]
    if not dev.enabled:
        return None
    try:
        return resolve_params(device, dev.params, dev.overrides or None)
    except (KeyError, ValueError):
        return None


def fsw_end_mode(cfg: FswConfig) -> int | None:
    """The mode number with which the flight software reports that its phase has
    reached its target (cfg.end_on_target_energy: the mode after "nominal" in its
    sequence, firmware_sim.stages.modes.Modes.end_check); the run stops when the
    flight software answers a tick in it. None: the flight software declares no end."""
    if not cfg.end_on_target_energy or "nominal" not in cfg.mode_sequence:
        return None
    seq = list(cfg.mode_sequence)
    return MODE_ID[seq[seq.index("nominal") + 1]]


def fsw_end_detail(fsw) -> str:
    """The run's end detail for the flight software's declared end: its estimate's
    E − E_t and 1σ when the flight software runs in this process (its event on the
    ground link otherwise)."""
    m = getattr(fsw, "modes", None)
    if m is None or m.target_reached_t_s is None:
        return "the flight software reported its orbit target reached (mode change)"
    return (f"the flight software declared its orbit target reached at t = {m.target_reached_t_s:.1f} s: "
            f"estimated E - E_t {m.target_energy_error_m2ps2:+.2f} m^2/s^2, 1 sigma "
            f"{m.target_energy_sigma_m2ps2:.2f} m^2/s^2")
