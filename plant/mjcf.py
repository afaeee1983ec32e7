"""MJCF generation: the MuJoCo model of a spacecraft, written from its spec.

One free body ("spacecraft") in the inertial frame with MuJoCo's gravity, contacts
and fluid forces off (gravity, drag, lift and SRP come from our environment models
through the passive-force callback), one child body per reaction wheel on a hinge
joint driven by a motor actuator, a site per thruster and per plate centre of
pressure, and visual-only geoms (bus box, plates, wheels) so that the exported
model opens in MuJoCo's own viewer.

The spacecraft body carries the dry structure, plates and propellant; the wheel
bodies carry the wheels' mass and rotor inertia, so that MuJoCo's composite inertia
equals `SpacecraftSpec.mass_properties()`.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from plant.spacecraft import SpacecraftSpec


def _v(x) -> str:
    return " ".join(repr(float(a)) for a in np.ravel(x))


def _fullinertia(i: np.ndarray) -> str:
    """MJCF's fullinertia order: ixx iyy izz ixy ixz iyz."""
    return _v([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])


def _zaxis_quat(axis) -> np.ndarray:
    """Quaternion [w,x,y,z] that rotates +z onto `axis` (for cylinders)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c < -1 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    v = np.cross(z, a)
    q = np.array([1.0 + c, *v])
    return q / np.linalg.norm(q)


def spacecraft_mjcf(spec: SpacecraftSpec, timestep_s: float = 0.1, propellant_kg: float | None = None,
                    integrator: str = "RK4", visual: bool = True) -> str:
    """The MJCF text of the spacecraft (origin of the world = Earth centre, GCRF axes).

    ``visual=False`` leaves out the light, the geoms and the sites: bodies, joints,
    inertias and actuators are the same, so the dynamics are identical, and MuJoCo has
    no frames to place at each of RK4's four stages (the plant steps this model; the
    exported and rendered models keep the visuals)."""
    m_body, com_body, i_body = spec.mass_properties(propellant_kg, include_wheels=False)
    hx, hy, hz = (0.5 * s for s in spec.bus.size_m)
    lines = [
        f'<mujoco model={quoteattr(spec.name)}>',
        '  <compiler angle="radian" autolimits="true" boundmass="0" boundinertia="0"/>',
        f'  <option timestep="{timestep_s!r}" integrator="{integrator}" gravity="0 0 0" density="0" viscosity="0">',
        # no contacts, joint limits or equalities: the constraint stage has nothing to do
    '    <flag contact="disable" gravity="disable" constraint="disable"/>',
        '  </option>',
        '  <visual><global offwidth="800" offheight="600"/><map znear="0.01" zfar="50"/></visual>',
        '  <worldbody>',
        '    <light pos="0 0 10" dir="0 0 -1" directional="true"/>',
        '    <body name="spacecraft" pos="0 0 0">',
        '      <freejoint name="root"/>',
        f'      <inertial pos="{_v(com_body)}" mass="{m_body!r}" fullinertia="{_fullinertia(i_body)}"/>',
        f'      <geom name="bus" type="box" size="{_v([hx, hy, hz])}" mass="0" contype="0" conaffinity="0" rgba="0.75 0.75 0.8 1"/>',
    ]
    lines = [ln for ln in lines if visual or not ln.lstrip().startswith(("<light", "<geom"))]
    for p in spec.plates if visual else ():
        n = np.asarray(p.normal)
        side = math.sqrt(p.area_m2)
        q = _zaxis_quat(n)
        lines.append(f'      <geom name={quoteattr("plate_" + p.name)} type="box" size="{_v([side / 2, side / 2, 0.001])}" '
                     f'pos="{_v(p.cp_m)}" quat="{_v(q)}" mass="0" contype="0" conaffinity="0" rgba="0.1 0.2 0.6 1"/>')
        lines.append(f'      <site name={quoteattr("cp_" + p.name)} pos="{_v(p.cp_m)}" size="0.005"/>')
    for t in spec.thrusters if visual else ():
        q = _zaxis_quat(t.force_direction_body())
        lines.append(f'      <site name={quoteattr("thruster_" + t.name)} pos="{_v(t.position_m)}" quat="{_v(q)}" '
                     'type="cylinder" size="0.01 0.01" rgba="0.9 0.3 0.1 1"/>')
    for w in spec.wheels:
        iw = spec.wheel_inertia_body(w)
        q = _zaxis_quat(w.axis)
        lines += [
            f'      <body name={quoteattr("wheel_" + w.name)} pos="{_v(w.position_m)}">',
            f'        <joint name={quoteattr("wheel_" + w.name)} type="hinge" axis="{_v(w.axis)}" pos="0 0 0"/>',
            f'        <inertial pos="0 0 0" mass="{max(w.mass_kg, 1e-6)!r}" fullinertia="{_fullinertia(iw)}"/>',
            f'        <geom type="cylinder" size="0.02 0.006" quat="{_v(q)}" mass="0" contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>',
            '      </body>',
        ]
        if not visual:
            del lines[-2]
    lines += ['    </body>', '  </worldbody>', '  <actuator>']
    for w in spec.wheels:
        lines.append(f'    <motor name={quoteattr("wheel_" + w.name)} joint={quoteattr("wheel_" + w.name)} gear="1" '
                     f'ctrlrange="{-w.max_torque_Nm!r} {w.max_torque_Nm!r}"/>')
    lines += ['  </actuator>', '</mujoco>', '']
    return "\n".join(lines)
