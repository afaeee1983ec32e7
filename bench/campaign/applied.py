"""Parameters as applied: each dispersed key's value read back from what a run is built from.

A sampled number proves nothing until the built objects hold it (Basilisk's Monte Carlo
dispersions were silently never applied because no one read the state back). For one
member's scenario this builds the plant, the sensor suite and the flight-software
configuration with the same `bench.run.build` functions a run uses, and reads every
dispersed key back from them, in the key's unit:

- `orbit.*` elements: from the plant's initial centre-of-mass state (Vallado Alg. 9);
- `attitude.q_ib`, `attitude.w_body_degps`, `attitude.pointing_error_rsw_deg`: from the
  plant's initial attitude, body rate and pointing-error rotation;
- `spacecraft.overrides.<path>`: from the spacecraft spec the plant holds;
- `actuators.thruster.*`: from the plant's thrusters (misalignment as the angle between
  the force direction the plant applies and the thruster's nominal direction);
- `environment.<option>`: from the plant's environment configuration;
- `sensors.<device>.rate_hz | latency_ticks | dropout_frac` and the noise overrides of the
  magnetometer and GPS: from the built device;
- `fsw.gains.*`, `fsw.burns.N.*`, `fsw.knowledge.*`: from the flight software's
  configuration table;
- `run.tick_hz`: from the plant's tick.

A key none of these covers is recorded from the validated scenario and listed in the
manifest as not read back (`READ_BACK` says which are).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.campaign.spec import FSW_GAINS
from bench.run.build import KNOWLEDGE_KEYS

_ELEMENTS = ("a_km", "altitude_km", "e", "inclination_deg", "raan_deg", "argp_deg", "true_anomaly_deg")
_SENSOR_TIMING = ("rate_hz", "latency_ticks", "dropout_frac")


def reads_back(key: str) -> bool:
    """Whether `key` is read back from a built object (else from the validated scenario)."""
    p = key.split(".")
    return ((p[0] == "orbit" and p[-1] in _ELEMENTS)
            or key in ("attitude.q_ib", "attitude.w_body_degps", "attitude.pointing_error_rsw_deg", "run.tick_hz")
            or (p[:2] == ["spacecraft", "overrides"] and len(p) > 2)
            or key in ("actuators.thruster.misalignment_deg", "actuators.thruster.position_m",
                       "actuators.thruster.thrust_noise_frac")
            or (p[0] == "environment" and len(p) == 2 and p[1] in _env_fields())
            or (p[0] == "sensors" and len(p) == 3 and p[2] in _SENSOR_TIMING)
            or key in ("sensors.mag.overrides.noise_nT", "sensors.gps.overrides.pos_noise_m",
                       "sensors.gps.overrides.vel_noise_mps")
            or (p[:2] == ["fsw", "gains"] and ".".join(p[2:]) in FSW_GAINS)
            or (p[:2] == ["fsw", "knowledge"] and len(p) == 3 and p[2] in KNOWLEDGE_KEYS)
            or (p[:2] == ["fsw", "burns"] and len(p) == 4))


def _env_fields() -> set[str]:
    import dataclasses
    from plant.plant import EnvironmentConfig
    return {f.name for f in dataclasses.fields(EnvironmentConfig)}


class Built:
    """The objects of one member's run, built as `bench.run.runner.run_scenario` builds them."""

    def __init__(self, scn):
        from bench.run.build import build_plant, build_sensors, fsw_config, spacecraft_of
        self.scn = scn
        self.spec = spacecraft_of(scn)
        self.plant = build_plant(scn, self.spec)
        self.suite = build_sensors(scn, self.spec)
        self.cfg = fsw_config(scn, self.spec, self.suite)

    def applied(self, keys) -> dict[str, Any]:
        return {k: _plain(self.value(k)) for k in keys}

    def value(self, key: str) -> Any:
        p = key.split(".")
        plant, cfg = self.plant, self.cfg
        if p[0] == "orbit" and p[-1] in _ELEMENTS:
            return self._element(p[-1])
        if key == "attitude.q_ib":
            from plant.plant import quat_from_matrix
            q = np.asarray(quat_from_matrix(plant.attitude_matrix()), float)
            return q if q[0] >= 0 else -q
        if key == "attitude.w_body_degps":
            return np.degrees(plant.body_rate())
        if key == "attitude.pointing_error_rsw_deg":
            q = plant.pointing_error_q
            if q is None:
                return [0.0, 0.0, 0.0]
            angle = 2.0 * math.atan2(float(np.linalg.norm(q[1:])), float(q[0]))
            axis = np.asarray(q[1:], float) / max(float(np.linalg.norm(q[1:])), 1e-300)
            w_, r_, s_ = np.degrees(angle * axis)  # body components are (W, R, S): bench.run.build
            return [r_, s_, w_]
        if key == "run.tick_hz":
            return 1e6 / plant.tick_us
        if p[:2] == ["spacecraft", "overrides"]:
            node: Any = plant.spec.model_dump(mode="json")
            for part in p[2:]:
                node = node[int(part)] if isinstance(node, list) else node[part]
            return node
        if key == "actuators.thruster.misalignment_deg":
            th = plant.spec.thrusters[0]
            cos = float(np.dot(th.force_direction_body(), th.direction))
            return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))
        if key == "actuators.thruster.position_m":
            return list(plant.spec.thrusters[0].position_m)
        if key == "actuators.thruster.thrust_noise_frac":
            return float(plant.thrusters.table[0, 2])
        if p[0] == "environment" and len(p) == 2 and p[1] in _env_fields():
            return getattr(plant.env, p[1])
        if p[0] == "sensors" and len(p) == 3 and p[2] in _SENSOR_TIMING:
            device = self.suite[p[1]].spec
            if p[2] == "rate_hz":
                return 1.0 / device.timing.dt_s
            if p[2] == "latency_ticks":
                return int(device.timing.latency_ticks)
            return float(device.availability.dropout_frac)
        if key == "sensors.mag.overrides.noise_nT":
            return float(self.suite["mag"].spec.errors.noise_sigma[0])
        if key == "sensors.gps.overrides.pos_noise_m":
            return float(self.suite["gps"].spec.errors.noise_sigma[0])
        if key == "sensors.gps.overrides.vel_noise_mps":
            return float(self.suite["gps"].spec.errors.noise_sigma[3])
        if p[:2] == ["fsw", "gains"]:
            return getattr(cfg, FSW_GAINS[".".join(p[2:])])
        if p[:2] == ["fsw", "knowledge"] and len(p) == 3 and p[2] in KNOWLEDGE_KEYS:
            return getattr(cfg, p[2])
        if p[:2] == ["fsw", "burns"] and len(p) == 4:
            return getattr(cfg.burns[int(p[2])], p[3])
        node = self.scn.to_dict()
        for part in p:
            node = node[int(part)] if isinstance(node, list) else node[part]
        return node

    def _element(self, name: str) -> float:
        from bench.scenario import R_EARTH_EQ_KM
        from firmware_sim.orbit.elements import rv_to_elements
        from plant.constants import GM_EARTH_M3PS2
        r, v = self.plant.com_state()
        el = rv_to_elements(r, v, mu=GM_EARTH_M3PS2)  # the plant's mu, as bench.run.build.elements_to_rv
        return {"a_km": el.a_m / 1e3, "altitude_km": el.a_m / 1e3 - R_EARTH_EQ_KM, "e": el.e,
                "inclination_deg": math.degrees(el.i_rad), "raan_deg": math.degrees(el.raan_rad),
                "argp_deg": math.degrees(el.argp_rad), "true_anomaly_deg": math.degrees(el.nu_rad)}[name]


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v
