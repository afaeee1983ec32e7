"""The report's plots: one function per plot, from a run's truth, flight-software and bus records.

This module owns what each PNG of the report shows: `PLOTS` lists (file stem, section
title, function) in reading order; each function takes the run's files (`RunFiles`)
and returns a matplotlib Figure and its caption (what it shows, with units), or raises
`Skip` saying which data is absent, so that no axes are drawn without data. Long
missions are thinned by a stride for drawing only; the figures of merit are computed
from every row (`bench.outputs.figures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, ScalarFormatter

from bench.outputs.faults import mark_faults, read_faults
from bench.outputs.figures import (R_EARTH_EQ_M, attitude_error_axes_rad, attitude_error_deg, indexed_columns,
                                    merge_on_time, osculating_perigee_apogee, quat_columns, vec_columns)

_MAX_PLOT_POINTS = 20000  # per line; a long mission is thinned by a stride for drawing only
_AXES = ("x", "y", "z")


class Skip(Exception):
    """A plot whose inputs are not in this run's files (the message says which)."""


@dataclass
class RunFiles:
    out_dir: Path
    summary: dict[str, Any]
    truth: pd.DataFrame | None
    fsw: pd.DataFrame | None
    notes: list[str] = field(default_factory=list)
    _both: pd.DataFrame | None = None
    _faults: list | None = None

    def faults(self) -> list[dict]:
        """The rows of faults.parquet ([] without one, or when it cannot be read)."""
        if self._faults is None:
            try:
                self._faults = read_faults(self.out_dir)
            except Exception as exc:  # noqa: BLE001 - a crashed run's file: the plots go on unmarked
                self.notes.append(f"faults.parquet could not be read ({type(exc).__name__}: {exc}).")
                self._faults = []
        return self._faults

    def need_truth(self, *cols: str) -> pd.DataFrame:
        return _need(self.truth, "truth.parquet", cols)

    def need_fsw(self, *cols: str) -> pd.DataFrame:
        return _need(self.fsw, "fsw.parquet", cols)

    def both(self) -> pd.DataFrame:
        if self._both is None:
            self.need_truth("t_s")
            self.need_fsw("t_s")
            self._both = merge_on_time(self.fsw, self.truth)
            if not len(self._both):
                raise Skip("truth.parquet and fsw.parquet share no sim times")
        return self._both


def _need(df: pd.DataFrame | None, name: str, cols: tuple[str, ...]) -> pd.DataFrame:
    if df is None:
        raise Skip(f"{name} is not in the run directory")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise Skip(f"{name} has no column {', '.join(missing)}")
    if not len(df):
        raise Skip(f"{name} is empty")
    return df


def _thin(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / _MAX_PLOT_POINTS)))


def _time_axis(t_s: np.ndarray) -> tuple[np.ndarray, str]:
    span = float(np.nanmax(t_s) - np.nanmin(t_s)) if len(t_s) else 0.0
    if span > 3 * 86400:
        return t_s / 86400.0, "sim time [d]"
    if span > 3 * 3600:
        return t_s / 3600.0, "sim time [h]"
    if span > 600:
        return t_s / 60.0, "sim time [min]"
    return t_s, "sim time [s]"


def _figure(rows: int = 1, height: float = 3.6) -> tuple[Figure, list]:
    fig = Figure(figsize=(9.0, height * rows), layout="constrained")
    axes = [fig.add_subplot(rows, 1, k + 1) for k in range(rows)]
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(useOffset=False)  # altitudes read as 400.2 km, not 0.2 + 4e2
    return fig, axes


def _log_y(ax) -> None:
    """Log scale; plain numbers (0.1, 1, 10) where the data sit within 0.01..1000, else
    matplotlib's 10^k labels (plain ones would round small decades to "0.00")."""
    ax.set_yscale("log")
    lo, hi = ax.get_ylim()
    if lo >= 0.01 and hi <= 1000.0:
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())


def _finite(x) -> bool:
    """Whether a column has any finite value to draw (an all-NaN line is no data)."""
    return bool(np.isfinite(np.asarray(x, dtype=float)).any())


def _robust_limit(values: np.ndarray, q: float = 99.0, margin: float = 1.3) -> float | None:
    """A symmetric axis limit that shows the bulk of |values| (percentile q, with a
    margin) instead of letting one start-up transient flatten the rest; None if no data."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q) * margin) if v.size and np.percentile(v, q) > 0 else None


def _plot_altitude(run: RunFiles) -> tuple[Figure, str]:
    truth = run.need_truth("t_s", *(f"r_eci_m_{a}" for a in _AXES), *(f"v_eci_mps_{a}" for a in _AXES))
    sl = _thin(len(truth))
    t, xlabel = _time_axis(truth["t_s"].to_numpy(dtype=float)[sl])
    r, v = vec_columns(truth, "r_eci_m")[sl], vec_columns(truth, "v_eci_mps")[sl]
    r_p, r_a = osculating_perigee_apogee(r, v)
    fig, (ax,) = _figure(height=4.0)
    ax.plot(t, (np.linalg.norm(r, axis=1) - R_EARTH_EQ_M) / 1e3, lw=0.8, label="|r| − R_E")
    ax.plot(t, (r_p - R_EARTH_EQ_M) / 1e3, lw=1.2, label="perigee (osculating)")
    ax.plot(t, (r_a - R_EARTH_EQ_M) / 1e3, lw=1.2, label="apogee (osculating)")
    if "altitude_m" in truth.columns:
        ax.plot(t, truth["altitude_m"].to_numpy(dtype=float)[sl] / 1e3, lw=0.6, alpha=0.6, label="geodetic altitude")
    ax.set(xlabel=xlabel, ylabel="altitude [km]", title="Altitude, osculating perigee and apogee")
    ax.legend(loc="best", fontsize=8)
    return fig, ("Radii minus the WGS-84 equatorial radius (6378.137 km); osculating elements from "
                 "r and v with μ = 3.986004418e14 m³/s².")


def _plot_energy(run: RunFiles) -> tuple[Figure, str]:
    """E − E_t of the truth (its energy column against the target energy: a truth column,
    or the summary's metrics.energy_target_m2ps2) and the flight software's estimate."""
    truth, fsw = run.truth, run.fsw
    target = (run.summary.get("metrics") or {}).get("energy_target_m2ps2")
    de_truth = None
    if truth is not None and {"t_s", "energy_m2ps2"} <= set(truth.columns):
        if "energy_target_m2ps2" in truth.columns:
            de_truth = (truth["energy_m2ps2"] - truth["energy_target_m2ps2"]).to_numpy(dtype=float)
        elif isinstance(target, (int, float)) and math.isfinite(target):
            de_truth = truth["energy_m2ps2"].to_numpy(dtype=float) - float(target)
    de_fsw = None
    if fsw is not None and {"t_s", "energy_error_m2ps2"} <= set(fsw.columns) and _finite(fsw["energy_error_m2ps2"]):
        de_fsw = fsw["energy_error_m2ps2"].to_numpy(dtype=float)
    if (de_truth is None or not _finite(de_truth)) and de_fsw is None:
        raise Skip("no target energy: energy control did not run (no fsw target orbit, and the flight "
                    "software's energy_error_m2ps2 is empty)")
    fig, (ax,) = _figure()
    xlabel = ""
    if de_truth is not None and _finite(de_truth):
        sl = _thin(len(truth))
        t, xlabel = _time_axis(truth["t_s"].to_numpy(dtype=float))
        ax.plot(t[sl], de_truth[sl], lw=0.8, label="truth E − E_t")
    if de_fsw is not None:
        sl = _thin(len(fsw))
        t, xlabel = _time_axis(fsw["t_s"].to_numpy(dtype=float))
        ax.plot(t[sl], de_fsw[sl], lw=0.8, label="flight-software estimate")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set(xlabel=xlabel, ylabel="E − E_t [m²/s²]", title="Specific orbital energy error (J2–J6)")
    ax.legend(loc="best", fontsize=8)
    return fig, ("Specific orbital energy E against the target E_t, m²/s², both in the J2–J6 model; sign as in "
                 "seed extract 000: negative = below the target energy.")


def _plot_thrust(run: RunFiles) -> tuple[Figure, str]:
    cols = indexed_columns(run.truth, "thrust_N")
    have_cmd = run.fsw is not None and {"t_s", "thrust_cmd_N"} <= set(run.fsw.columns)
    if not cols and not have_cmd:
        raise Skip("neither truth thrust_N_k nor fsw thrust_cmd_N is logged")
    have_mass = run.truth is not None and "mass_kg" in run.truth.columns
    fig, axes = _figure(rows=2 if have_mass else 1)
    ax = axes[0]
    xlabel = ""
    if have_cmd:
        sl = _thin(len(run.fsw))
        t, xlabel = _time_axis(run.fsw["t_s"].to_numpy(dtype=float))
        ax.step(t[sl], run.fsw["thrust_cmd_N"].to_numpy(dtype=float)[sl] * 1e3, where="post", lw=0.8, label="commanded")
    if cols and "t_s" in run.truth.columns:
        sl = _thin(len(run.truth))
        t, xlabel = _time_axis(run.truth["t_s"].to_numpy(dtype=float))
        ax.plot(t[sl], run.truth[cols].sum(axis=1).to_numpy(dtype=float)[sl] * 1e3, lw=0.8, label="actual (plant)")
    ax.set(xlabel=xlabel, ylabel="thrust [mN]", title="Thrust")
    ax.legend(loc="best", fontsize=8)
    if have_mass:
        sl = _thin(len(run.truth))
        t, xlabel = _time_axis(run.truth["t_s"].to_numpy(dtype=float))
        axes[1].plot(t[sl], run.truth["mass_kg"].to_numpy(dtype=float)[sl], lw=0.8)
        axes[1].set(xlabel=xlabel, ylabel="mass [kg]")
    return fig, "Commanded (flight software) and actual (plant, with thrust noise) thrust."


def _plot_attitude(run: RunFiles) -> tuple[Figure, str]:
    both = run.both()
    q_true = quat_columns(both, "q_ib")
    if q_true is None:
        raise Skip("truth.parquet has no q_ib_w/x/y/z")
    estimates = [(label, quat_columns(both, p)) for label, p in (("QUEST", "q_quest"), ("attitude filter", "q_est"))]
    estimates = [(label, q) for label, q in estimates if q is not None]
    if not estimates:
        raise Skip("fsw.parquet has neither q_quest_* nor q_est_*")
    sigma = vec_columns(both, "att_sigma_rad")
    q_est = quat_columns(both, "q_est")
    per_axis = sigma is not None and q_est is not None
    fig, axes = _figure(rows=2 if per_axis else 1)
    sl = _thin(len(both))
    t, xlabel = _time_axis(both["t_s"].to_numpy(dtype=float))
    ax = axes[0]
    for label, q in estimates:
        ax.plot(t[sl], attitude_error_deg(q_true, q)[sl], lw=0.8, label=label)
    if sigma is not None:
        ax.plot(t[sl], np.degrees(3 * np.linalg.norm(sigma, axis=1))[sl], "k--", lw=0.8, label="filter 3σ (‖σ‖)")
    ax.set(xlabel=xlabel, ylabel="error angle [deg]", title="Attitude error against truth")
    _log_y(ax)
    ax.legend(loc="best", fontsize=8)
    note = ""
    if per_axis:
        err = np.degrees(attitude_error_axes_rad(q_true, q_est))
        three = np.degrees(3 * sigma)
        lim = _robust_limit(np.concatenate([err.ravel(), three.ravel()]))
        if lim is not None:
            axes[1].set_ylim(-lim, lim)
            clipped = int(np.sum(np.any(np.abs(np.nan_to_num(err)) > lim, axis=1)))
            if clipped:
                note = (f" Per-axis panel: y range at 1.3 × the 99th percentile of |error| and 3σ "
                        f"({lim:.3g}°); {clipped} samples (the filter's start-up) lie off the axis.")
        for k, a in enumerate(_AXES):
            line, = axes[1].plot(t[sl], err[sl, k], lw=0.8, label=f"{a}")
            axes[1].plot(t[sl], three[sl, k], lw=0.5, ls="--", color=line.get_color())
            axes[1].plot(t[sl], -three[sl, k], lw=0.5, ls="--", color=line.get_color())
        axes[1].set(xlabel=xlabel, ylabel="filter error [deg]", title="Filter error per body axis with ±3σ")
        axes[1].legend(loc="best", fontsize=8, ncols=3)
    return fig, ("Error angle 2·acos|(q_truth* ⊗ q_est)_w| in degrees, log scale; per-axis error 2·δq_vec in the "
                 "body frame, degrees, with the filter's ±3σ." + note)


def _plot_rates(run: RunFiles) -> tuple[Figure, str]:
    truth = run.need_truth("t_s", *(f"w_body_radps_{a}" for a in _AXES))
    sl = _thin(len(truth))
    t, xlabel = _time_axis(truth["t_s"].to_numpy(dtype=float))
    w = np.degrees(vec_columns(truth, "w_body_radps"))
    fig, (ax,) = _figure()
    for k, a in enumerate(_AXES):
        ax.plot(t[sl], w[sl, k], lw=0.8, label=a)
    ax.plot(t[sl], np.linalg.norm(w, axis=1)[sl], "k", lw=0.8, label="|ω|")
    ax.set(xlabel=xlabel, ylabel="body rate [deg/s]", title="Body angular rate (truth)")
    ax.legend(loc="best", fontsize=8, ncols=4)
    return fig, "Angular rate of the body with respect to inertial space, body axes."


def _plot_wheels(run: RunFiles) -> tuple[Figure, str]:
    truth = run.need_truth("t_s")
    speeds = indexed_columns(truth, "wheel_speed_radps")
    if not speeds:
        raise Skip("truth.parquet has no wheel_speed_radps_n")
    torques = indexed_columns(truth, "wheel_torque_Nm")
    cmds = indexed_columns(run.fsw, "wheel_torque_cmd_Nm") if run.fsw is not None and "t_s" in run.fsw.columns else []
    fig, axes = _figure(rows=2 if (torques or cmds) else 1)
    sl = _thin(len(truth))
    t, xlabel = _time_axis(truth["t_s"].to_numpy(dtype=float))
    for name in speeds:
        axes[0].plot(t[sl], truth[name].to_numpy(dtype=float)[sl] * 60 / (2 * math.pi), lw=0.8,
                     label=f"wheel {name.rsplit('_', 1)[1]}")
    axes[0].set(xlabel=xlabel, ylabel="speed [rpm]", title="Reaction wheels")
    axes[0].legend(loc="best", fontsize=8, ncols=4)
    if torques or cmds:
        for name in torques:
            axes[1].plot(t[sl], truth[name].to_numpy(dtype=float)[sl] * 1e3, lw=0.8,
                         label=f"actual {name.rsplit('_', 1)[1]}")
        if cmds:
            fsl = _thin(len(run.fsw))
            tf, _ = _time_axis(run.fsw["t_s"].to_numpy(dtype=float))
            for name in cmds:
                axes[1].step(tf[fsl], run.fsw[name].to_numpy(dtype=float)[fsl] * 1e3, where="post", lw=0.6,
                             ls="--", label=f"commanded {name.rsplit('_', 1)[1]}")
        axes[1].set(xlabel=xlabel, ylabel="torque [mN·m]")
        axes[1].legend(loc="best", fontsize=7, ncols=3)
    return fig, "Wheel speeds relative to the body; motor torque applied (plant) and commanded (flight software)."


def _plot_residuals(run: RunFiles) -> tuple[Figure, str]:
    fsw = run.need_fsw("t_s")
    cols = [c for c in fsw.columns if "resid" in c and _finite(fsw[c])]
    loss = fsw["quest_loss"].to_numpy(dtype=float) if "quest_loss" in fsw.columns else np.array([])
    have_loss = bool((np.isfinite(loss) & (loss > 0)).any())
    if not cols and not have_loss:
        raise Skip("fsw.parquet has no residual column with data and no positive quest_loss")
    fig, axes = _figure(rows=int(bool(cols)) + int(have_loss))
    sl = _thin(len(fsw))
    t, xlabel = _time_axis(fsw["t_s"].to_numpy(dtype=float))
    k = 0
    if cols:
        for name in cols:
            axes[0].plot(t[sl], fsw[name].to_numpy(dtype=float)[sl], lw=0.6, label=name)
        axes[0].set(xlabel=xlabel, ylabel="residual", title="Sensor residuals")
        axes[0].legend(loc="best", fontsize=7, ncols=3)
        k = 1
    if have_loss:
        shown = np.where(loss > 0, loss, np.nan)
        axes[k].plot(t[sl], shown[sl], lw=0.6)
        axes[k].set(xlabel=xlabel, ylabel="loss [-]", title="QUEST loss function (Wahba), dimensionless")
        _log_y(axes[k])
    parts = []
    if cols:
        parts.append("residuals logged by the flight software (" + ", ".join(cols) + ")")
    if have_loss:
        parts.append("QUEST's Wahba loss L(A) = ½ Σ aᵢ|bᵢ − A rᵢ|² (column quest_loss; Shuster & Oh 1981), "
                     "log scale, drawn where positive")
    return fig, "; ".join(parts).capitalize() + "."


def _plot_orbit_ekf(run: RunFiles) -> tuple[Figure, str]:
    both = run.both()
    r_est, r_true = vec_columns(both, "r_est_eci_m"), vec_columns(both, "r_eci_m")
    v_est, v_true = vec_columns(both, "v_est_eci_mps"), vec_columns(both, "v_eci_mps")
    if r_est is None or r_true is None:
        raise Skip("need r_est_eci_m_* (fsw) and r_eci_m_* (truth)")
    rows = 2 if (v_est is not None and v_true is not None) else 1
    fig, axes = _figure(rows=rows)
    sl = _thin(len(both))
    t, xlabel = _time_axis(both["t_s"].to_numpy(dtype=float))
    panels = [(axes[0], r_est - r_true, vec_columns(both, "pos_sigma_m"), "position error [m]")]
    if rows == 2:
        panels.append((axes[1], v_est - v_true, vec_columns(both, "vel_sigma_mps"), "velocity error [m/s]"))
    for ax, err, sigma, ylabel in panels:
        for k, a in enumerate(_AXES):
            line, = ax.plot(t[sl], err[sl, k], lw=0.7, label=a)
            if sigma is not None:
                ax.plot(t[sl], 3 * sigma[sl, k], lw=0.5, ls="--", color=line.get_color())
                ax.plot(t[sl], -3 * sigma[sl, k], lw=0.5, ls="--", color=line.get_color())
        ax.set(xlabel=xlabel, ylabel=ylabel)
        ax.legend(loc="best", fontsize=8, ncols=3)
    axes[0].set_title("Orbit EKF error (estimate − truth, ECI axes) with ±3σ")
    return fig, "Flight-software orbit estimate against truth at common sim times (merge_asof on t_s)."


def _plot_bus(run: RunFiles) -> tuple[Figure, str]:
    """Frames per second of sim time on the bus, by the node the DBC says sends each id,
    read from can.log (candump format, stamped epoch + sim time)."""
    path = run.out_dir / "can.log"
    if not path.is_file() or path.stat().st_size == 0:
        raise Skip("can.log was not written (output.can_log = false, or no frame was sent)")
    from protocols.can_codec import CanCodec
    codec = CanCodec()
    plant_ids = set(codec.ids_sent_by("PLANT"))
    t_s, from_plant = [], []
    with path.open() as f:
        for line in f:
            try:
                stamp, _, frame = line.split()
                t_s.append(float(stamp.strip("()")))
                from_plant.append(int(frame.split("#", 1)[0], 16) in plant_ids)
            except ValueError:
                continue  # a torn last line of a killed run
    if not t_s:
        raise Skip("can.log has no readable frame")
    # stamps are the mission clock (epoch + sim time) and the first frame goes out at sim time 0
    t = np.asarray(t_s) - t_s[0]
    plant = np.asarray(from_plant)
    edges = np.arange(math.floor(t.min()), math.floor(t.max()) + 2.0)
    centres = 0.5 * (edges[:-1] + edges[1:])
    tc, xlabel = _time_axis(centres)
    n_plant, _ = np.histogram(t[plant], edges)
    n_fsw, _ = np.histogram(t[~plant], edges)
    fig, (ax,) = _figure(height=3.2)
    sl = _thin(len(centres))
    ax.step(tc[sl], n_plant[sl], where="mid", lw=0.8, label="plant (sync, sensors)")
    ax.step(tc[sl], n_fsw[sl], where="mid", lw=0.8, label="flight software (commands, acks, health)")
    ax.set(xlabel=xlabel, ylabel="frames per s", title="CAN traffic per second of sim time")
    ax.legend(loc="best", fontsize=8)
    load = run.summary.get("can_bus_load")
    tail = f" Mean bus load {100 * float(load):.2f} % of 1 Mbit/s (summary.json)." if isinstance(load, (int, float)) else ""
    return fig, f"Frames per second of sim time from can.log ({t.size:,} frames), by sender per the DBC.{tail}"


def _plot_ground_track(run: RunFiles) -> tuple[Figure, str]:
    truth = run.need_truth("lat_deg", "lon_deg")
    sl = _thin(len(truth))
    lon = ((truth["lon_deg"].to_numpy(dtype=float) + 180.0) % 360.0) - 180.0
    lat = truth["lat_deg"].to_numpy(dtype=float)
    fig, (ax,) = _figure(height=4.5)
    if "sun_fraction" in truth.columns:
        points = ax.scatter(lon[sl], lat[sl], c=truth["sun_fraction"].to_numpy(dtype=float)[sl], s=2,
                            cmap="cividis", vmin=0.0, vmax=1.0)
        fig.colorbar(points, ax=ax, label="sun fraction (0 = umbra)")
    else:
        ax.scatter(lon[sl], lat[sl], s=2)
    ax.set(xlim=(-180, 180), ylim=(-90, 90), xlabel="longitude [deg]", ylabel="latitude [deg]",
           title="Ground track", xticks=range(-180, 181, 30), yticks=range(-90, 91, 30))
    ax.set_aspect("equal")
    return fig, "Geodetic latitude and longitude; colour shows eclipses. No coastline is drawn (none is shipped)."


def _plot_modes(run: RunFiles) -> tuple[Figure, str]:
    fsw = run.need_fsw("t_s", "mode")
    t, xlabel = _time_axis(fsw["t_s"].to_numpy(dtype=float))
    mode = fsw["mode"].to_numpy(dtype=float)
    fig, (ax,) = _figure(height=2.8)
    ax.step(t, mode, where="post", lw=1.0)
    if "mode_name" in fsw.columns:
        names = fsw.drop_duplicates("mode")[["mode", "mode_name"]]
        ax.set_yticks(names["mode"].to_numpy(dtype=float), names["mode_name"].astype(str).tolist())
    if "degraded" in fsw.columns:
        bad = fsw["degraded"].to_numpy(dtype=bool)
        if bad.any():
            ax.fill_between(t, 0, 1, where=bad, transform=ax.get_xaxis_transform(), color="tab:red",
                            alpha=0.2, step="post", label="degraded")
            ax.legend(loc="best", fontsize=8)
    ax.set(xlabel=xlabel, title="Flight-software mode")
    return fig, "Mode timeline; shaded where the flight software reported degraded operation."


_TIME_UNIT_S = {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}   # _time_axis's labels


def _with_faults(plot: Callable[[RunFiles], tuple[Figure, str]]) -> Callable[[RunFiles], tuple[Figure, str]]:
    """`plot` with the run's faults marked (bench.outputs.faults.mark_faults) on each of
    its axes when it is a time plot (an x axis labelled by `_time_axis`), in its unit."""
    def draw(run: RunFiles) -> tuple[Figure, str]:
        fig, caption = plot(run)
        faults = run.faults()
        labels = [ax.get_xlabel() for ax in fig.axes]
        unit = next((lb[len("sim time ["):-1] for lb in labels if lb.startswith("sim time [")), None)
        if not faults or unit not in _TIME_UNIT_S:
            return fig, caption
        k = _TIME_UNIT_S[unit]
        scaled = [dict(f, t_start_s=f["t_start_s"] / k, t_end_s=(f["t_end_s"] / k if f["t_end_s"] is not None
                                                                else None)) for f in faults]
        for ax in fig.axes:
            mark_faults(ax, scaled)
        return fig, caption + f" Shaded from a dashed line: each of the {len(faults)} faults injected " \
                              "(faults.parquet), labelled unit.type."
    draw.__name__ = plot.__name__
    return draw


# (file stem, section title, function): the order a person reads the report in; every
# time plot carries the run's faults
PLOTS: tuple[tuple[str, str, Callable[[RunFiles], tuple[Figure, str]]], ...] = tuple(
    (stem, title, _with_faults(plot)) for stem, title, plot in (
        ("altitude", "Altitude", _plot_altitude),
        ("energy", "Energy error", _plot_energy),
        ("thrust", "Thrust", _plot_thrust),
        ("attitude_error", "Attitude error", _plot_attitude),
        ("body_rate", "Body rate", _plot_rates),
        ("wheels", "Reaction wheels", _plot_wheels),
        ("residuals", "Sensor residuals", _plot_residuals),
        ("orbit_ekf", "Orbit EKF", _plot_orbit_ekf),
        ("bus", "CAN traffic", _plot_bus),
        ("ground_track", "Ground track", _plot_ground_track),
        ("modes", "Modes", _plot_modes),
    ))
