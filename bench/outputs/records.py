"""The run's records as it goes: truth rows, the candump log, tick profiles, jitter figures.

Owns what a run writes besides the flight software's own log: one truth row per
logged tick (`truth_row`), every CAN frame in candump format on the mission clock
(`CanLog`: scenario epoch + sim time, as Unix time), the wall time per phase of the tick loop (`TickProfile`), real-time
jitter figures, an empty readable table where a log never started, and the count of
a tlog's messages.
"""

from __future__ import annotations

import math
from pathlib import Path

import can
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

# ------------------------------------------------------------------------------ records

def truth_row(truth, plant) -> dict:
    row = {"t_s": truth.t_us * 1e-6, "tick": truth.tick}
    for name, axes in (("r_eci_m", "xyz"), ("v_eci_mps", "xyz"), ("q_ib", "wxyz"), ("w_body_radps", "xyz"),
                       ("b_body_nT", "xyz"), ("sun_body_unit", "xyz"), ("f_ng_body_mps2", "xyz")):
        v = getattr(truth, name)
        for i, a in enumerate(axes):
            row[f"{name}_{a}"] = float(v[i])
    row["sun_fraction"] = float(truth.sun_fraction)
    row["altitude_m"] = float(truth.altitude_m)
    row["mass_kg"] = float(truth.mass_kg)
    row["propellant_kg"] = plant.propellant_kg()
    row["lat_deg"] = math.degrees(plant.llh[0])
    row["lon_deg"] = math.degrees(plant.llh[1])
    for k, w in enumerate(truth.wheel_speed_radps):
        row[f"wheel_speed_radps_{k}"] = float(w)
    for k, w in enumerate(truth.wheel_torque_Nm):
        row[f"wheel_torque_Nm_{k}"] = float(w)
    for k, w in enumerate(truth.thrust_N):
        row[f"thrust_N_{k}"] = float(w)
    row["energy_m2ps2"] = plant.specific_energy_m2ps2(truth.r_eci_m, truth.v_eci_mps)   # its own gravity model
    return row

_UNIX_EPOCH_JD = 2440587.5  # 1970-01-01T00:00:00 UTC


def epoch_unix_us(epoch) -> int:
    """The scenario epoch (plant.environment.time.Epoch) as integer Unix microseconds: the
    zero of can.log's clock. Unix time counts no leap seconds, as UTC days read."""
    return int(round(((epoch.jd1_utc - _UNIX_EPOCH_JD) + epoch.jd2_utc) * 86400e6))


def can_log_sim_time_s(path: Path) -> float:
    """Sim time of the last complete line of a candump log being written, 0.0 when none is
    there yet: how far a running run has got, from outside. The log's stamps are epoch +
    sim time and its first frame is sent at sim time 0, so sim time = last stamp - first."""
    try:
        with path.open("rb") as f:
            first = f.readline()
            f.seek(max(0, path.stat().st_size - 200))
            lines = f.read().splitlines()
        if len(lines) < 2 or not first.endswith(b"\n"):
            return 0.0
        return _stamp_s(lines[-2]) - _stamp_s(first)
    except (OSError, ValueError, IndexError):
        return 0.0


def _stamp_s(line: bytes) -> float:
    return float(line.split(b")")[0][1:])


class CanLog:
    """Every frame as candump writes it (`(time) can0 ID#DATA`), time = the mission clock:
    `epoch_us` (Unix microseconds of the scenario epoch, `epoch_unix_us`) + sim time, so
    python-can's and can-utils' tools show the date of the mission (0 gives sim time)."""

    def __init__(self, path: Path | None, epoch_us: int = 0):
        self.f = path.open("w") if path else None
        self.frames = 0
        self.bits = 0
        self.epoch_us = int(epoch_us)

    def write(self, t_s: float, msg: can.Message) -> None:
        self.write_all(t_s, (msg,))

    def write_all(self, t_s: float, msgs) -> None:
        """Frames sharing one time stamp (a tick's burst), with one write to the file."""
        self.frames += len(msgs)
        for msg in msgs:
            n = len(msg.data)
            self.bits += 8 * n + 44 + (34 + 8 * n - 1) // 4  # worst-case stuffed classic frame
        if self.f is not None:
            # integer µs: epoch + sim time in one float would round the last digit
            us = self.epoch_us + round(t_s * 1e6)
            stamp = f"({us // 1_000_000}.{us % 1_000_000:06d}) can0 "
            self.f.write("".join([f"{stamp}{m.arbitration_id:03X}#{m.data.hex().upper()}\n" for m in msgs]))

    def close(self) -> None:
        if self.f is not None:
            self.f.close()
            self.f = None

class TickProfile:
    """Wall time per phase of the tick loop, summed; `means_us()` per tick for the summary."""

    PHASES = ("truth", "sensors", "link", "plant_step")  # link includes the truth log (written meanwhile)

    def __init__(self):
        self.total_s = dict.fromkeys(self.PHASES, 0.0)
        self.ticks = 0          # ticks through the Python path
        self.express_s = 0.0    # wall time in express ticks (bench.run.express)

    def means_us(self) -> dict:
        n = max(self.ticks, 1)
        return {f"{k}_us": v / n * 1e6 for k, v in self.total_s.items()}

def jitter_figures(late_s: list[float]) -> dict:
    """Tick-deadline jitter: each SYNC's send time against the absolute schedule
    t0 + k dt / f, with t0 the schedule's earliest-aligned tick (so the figures are
    lateness >= 0, whichever clock read started the schedule)."""
    if not late_s:
        return {}
    ms = (np.asarray(late_s) - min(late_s)) * 1e3
    return {"tick_jitter_p50_ms": float(np.percentile(ms, 50)), "tick_jitter_p99_ms": float(np.percentile(ms, 99)),
            "tick_jitter_max_ms": float(ms.max())}

def write_empty_table(path: Path) -> None:
    """A readable, empty fsw.parquet when the flight software logged nothing (killed before
    its first batch, or foreign code that keeps its own logs)."""
    pq.write_table(pa.table({"tick": pa.array([], pa.int64()), "t_s": pa.array([], pa.float64())}), str(path))

def count_tlog(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        from pymavlink import mavutil
        conn = mavutil.mavlink_connection(str(path))
        n = 0
        while conn.recv_match(blocking=False) is not None:
            n += 1
        conn.close()
        return n
    except Exception:  # noqa: BLE001 - a count, not a requirement
        return 0
