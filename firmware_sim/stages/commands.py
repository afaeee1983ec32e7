"""The command-encoding stage: the control stage's outputs as raw DBC signals.

Wheel torques (one WHEEL_TORQUE_CMD frame per three wheels), magnetorquer dipoles
(MTQ_CMD) and the thrust level (THRUST_CMD, zero when off), each quantised by the
codec (`CanCodec.from_physical`, the one rounding of every caller) and stamped with
the tick they answer; the enable masks name the wheels fitted.
"""

from __future__ import annotations


def encode(codec, model, outputs, tick_mod: int) -> list[tuple[str, dict[str, int]]]:
    """The commands of `outputs` (the control stage's state) for tick `tick_mod`."""
    fp = codec.from_physical
    n_wheels = model.n_wheels
    torque = outputs.wheel_torque_cmd
    t8 = tick_mod % 256
    out = []
    tq = {f"torque_{k}": float(torque[k]) if k < n_wheels else 0.0 for k in range(3)}
    raw = fp("WHEEL_TORQUE_CMD_0", tq)
    raw.update(tick_mod=t8, enable_mask=(1 << min(n_wheels, 3)) - 1)
    out.append(("WHEEL_TORQUE_CMD_0", raw))
    if n_wheels > 3:
        tq = {f"torque_{k}": float(torque[k]) if k < n_wheels else 0.0 for k in range(3, 6)}
        raw = fp("WHEEL_TORQUE_CMD_1", tq)
        raw.update(tick_mod=t8, enable_mask=(1 << (n_wheels - 3)) - 1)
        out.append(("WHEEL_TORQUE_CMD_1", raw))
    dipole = outputs.dipole_cmd
    raw = fp("MTQ_CMD", {"dipole_x": dipole[0], "dipole_y": dipole[1], "dipole_z": dipole[2]})
    raw.update(tick_mod=t8, enable=1)
    out.append(("MTQ_CMD", raw))
    raw = fp("THRUST_CMD", {"thrust": outputs.thrust_cmd_N if outputs.thrust_on else 0.0})
    raw.update(thruster_id=model.cfg.thruster_id, on=int(outputs.thrust_on), tick_mod=t8)
    out.append(("THRUST_CMD", raw))
    return out
