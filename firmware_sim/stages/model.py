"""The flight software's model block: what its configuration table implies, derived once.

Everything a stage needs from `FswConfig` beyond the raw values (rotation matrices of
the sensor mountings, the thruster's torque axis, the force model and filter specs,
the controller spec, its allocation around the wheels FDIR declared failed) is computed
here, at start and again on a parameter set or a wheel failure, so no
stage recomputes it per cycle. The block is replaced, never changed in place: a
stage reading `model` in one cycle sees one consistent table.
"""

from __future__ import annotations

import numpy as np

from firmware_sim import manoeuvre as mnv
from firmware_sim import mathutil as mu
from firmware_sim.attitude import control, mekf
from firmware_sim.config import FswConfig
from firmware_sim.orbit import ekf as orbit_ekf
from firmware_sim.orbit.models import ForceModelSpec


def secondary_axis(axis) -> tuple:
    """The body axis that fixes the roll of a velocity-aligned target about `axis`."""
    a = np.asarray(axis, float)
    return (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)


class FswModel:
    """The frozen block of one configuration table (rebuilt, not edited, on PARAM_SET)."""

    __slots__ = ("cfg", "inertia", "wheel_axes", "n_wheels", "c_body_mag", "c_body_gyro", "c_body_fss",
                 "css_normals", "thrust_axis", "thrust_axis_cfg", "secondary_axis", "torque_axis", "lever_m",
                 "force", "ekf_spec", "mekf_spec", "ctrl_spec")

    def __init__(self, cfg: FswConfig, failed_wheels: tuple = ()):
        self.cfg = cfg
        self.inertia = np.asarray(cfg.inertia_kgm2, float)
        self.wheel_axes = np.asarray(cfg.wheel_axes_body, float)  # (n, 3)
        self.n_wheels = len(self.wheel_axes)
        # q_sensor_body maps body vectors into the sensor frame (the sensors' convention):
        # sensor -> body is its transpose
        self.c_body_mag = mu.quat_to_dcm(np.asarray(cfg.mag_q_sensor_body, float)).T
        self.c_body_gyro = mu.quat_to_dcm(np.asarray(cfg.gyro_q_sensor_body, float)).T
        self.c_body_fss = mu.quat_to_dcm(np.asarray(cfg.fss_q_sensor_body, float)).T
        self.css_normals = np.asarray(cfg.css_normals_body, float)
        self.thrust_axis = mu.unit(np.asarray(cfg.thruster_axis_body, float))
        # the nominal (velocity-aligned) target's axes, as configured
        self.thrust_axis_cfg = np.asarray(cfg.thruster_axis_body, float)
        self.secondary_axis = np.asarray(secondary_axis(cfg.thruster_axis_body), float)
        self.torque_axis, self.lever_m = mnv.torque_axis(cfg.thruster_position_body_m, cfg.com_body_m,
                                                         self.thrust_axis)
        self.force = ForceModelSpec(mass_kg=cfg.mass_kg, cd_area_m2=cfg.drag_cd * cfg.drag_area_m2,
                                    zonal_degree=int(cfg.orbit_zonal_degree))
        self.ekf_spec = orbit_ekf.OrbitEkfSpec(force=self.force, q_sqrt_m_s1p5=cfg.ekf_q_sqrt_m_s1p5,
                                               sigma_r_m=cfg.gps_sigma_r_m, sigma_v_mps=cfg.gps_sigma_v_mps)
        self.mekf_spec = mekf.MekfSpec(sigma_v_rad_sqrts=cfg.gyro_arw_rad_sqrts, sigma_u_rad_s1p5=cfg.gyro_rrw_rad_s1p5)
        self.ctrl_spec = control.AttitudeControlSpec(
            inertia_kgm2=self.inertia, kp_Nm=cfg.kp_Nm, kd_Nms=cfg.kd_Nms, w_max_radps=cfg.slew_rate_max_radps,
            tau_max_Nm=cfg.wheel_max_torque_Nm,
            h_max_Nms=0.9 * cfg.wheel_rotor_inertia_kgm2 * cfg.wheel_max_speed_radps,
            wheel_axes_body=self.wheel_axes.T)
        if failed_wheels:
            # the allocation flies around the failed wheels (FDIR): their columns out of
            # the pseudo-inverse, so they are commanded nothing and the others make the torque
            axes = self.wheel_axes.T.copy()
            axes[:, list(failed_wheels)] = 0.0
            object.__setattr__(self.ctrl_spec, "wheel_pinv", np.linalg.pinv(axes))

    def h_axis(self, w_body, h_w) -> float:
        """Angular momentum about the thruster's torque axis, â·(J ω + A h_w)."""
        return float(self.torque_axis @ (self.inertia @ w_body + self.wheel_axes.T @ h_w))
