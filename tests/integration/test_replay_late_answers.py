"""`cubesat-bench replay` of a run whose ticks were answered late or not at all, as a
real-time run records them.

Reference: protocols/lockstep.py (each command frame carries its tick's tick_mod mod
256, each TICK_ACK its SYNC's t_us; in real time the plant sends the next SYNC at the
deadline whether or not the answer came) and bench/run/links.py (the plant logs every
frame as it receives it). So a late answer lies in the log after a later tick's SYNC;
the recording is built here from a clean direct run's log by moving answers exactly so.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.run.replay import replay
from bench.run.runner import RunOptions, run_scenario
from bench.scenario import REPO_ROOT, load_scenario
from protocols.can_codec import CanCodec

pytestmark = pytest.mark.timeout(300)

SYNC_ID = CanCodec().ids["SYNC"]


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    scn = load_scenario(REPO_ROOT / "scenarios" / "quickstart.toml", ["output.plots=false", "output.can_log=true"])
    summary = run_scenario(scn, RunOptions(out_dir=out, mode="direct", duration_s=4.0, quiet=True, report=False))
    assert summary["end_reason"] == "completed"
    return out


def _ticks_of(log: str) -> list[list[str]]:
    """The log's lines grouped per tick (each group starts at a SYNC)."""
    groups: list[list[str]] = []
    for line in log.splitlines(keepends=True):
        if line.split()[2].startswith(f"{SYNC_ID:03X}#"):
            groups.append([])
        groups[-1].append(line)
    return groups


def _split_answer(group: list[str]) -> tuple[list[str], list[str]]:
    """(plant's frames up to TICK_END, the flight software's answer after it)."""
    end_id = f"{CanCodec().ids['TICK_END']:03X}#"
    k = next(i for i, line in enumerate(group) if line.split()[2].startswith(end_id))
    return group[:k + 1], group[k + 1:]


def _write(run: Path, dst: Path, groups: list[list[str]]) -> None:
    dst.mkdir()
    for name in ("fsw_config.json", "fsw.parquet"):
        (dst / name).write_bytes((run / name).read_bytes())
    (dst / "can.log").write_text("".join(line for g in groups for line in g))


def test_clean_run_replays_identical(clean_run):
    res = replay(clean_run)
    assert res.identical and res.ticks == 40, res.message


def test_answers_after_later_ticks_replay_as_recorded(clean_run, tmp_path):
    """Ticks 1..11 answered after the next tick's frames, ticks 5 and 6 both after tick 7's
    (two deadlines missed): still identical over 40 ticks. Before the answers were
    matched by their stamps this read "THRUST_CMD missing in the recorded commands"."""
    groups = _ticks_of((clean_run / "can.log").read_text())
    assert len(groups) == 40
    parts = [list(_split_answer(g)) for g in groups]
    for k in range(1, 12):
        if k in (5, 6):
            continue
        head, answer = parts[k]
        parts[k][1] = []
        parts[k + 1][1] = answer + parts[k + 1][1]   # after the next tick's SYNC and samples
    for k in (5, 6):
        answer = parts[k][1]
        parts[k][1] = []
        parts[7][1] = answer + parts[7][1]
    late = [head + answer for head, answer in parts]
    assert late != groups                            # the answers did move
    _write(clean_run, tmp_path / "late", late)
    res = replay(tmp_path / "late")
    assert res.identical and res.ticks == 40, res.message


def test_a_tick_without_any_recorded_answer_is_cycled_not_compared(clean_run, tmp_path):
    """Tick 20's answer never reached the plant (lost, or the run ended): the flight
    software ran that cycle, so the replay runs it too, and the later ticks still agree."""
    groups = _ticks_of((clean_run / "can.log").read_text())
    head, _ = _split_answer(groups[20])
    groups[20] = head
    _write(clean_run, tmp_path / "lost", groups)
    res = replay(tmp_path / "lost")
    assert res.identical and res.ticks == 40, res.message
    assert "1 ticks without a recorded answer" in res.message


def test_a_changed_answer_is_still_caught_when_late(clean_run, tmp_path):
    """Matching by stamps does not hide a divergence: tick 3's late answer with one
    wheel command's bytes changed is reported at t = 0.3 s."""
    codec = CanCodec()
    groups = _ticks_of((clean_run / "can.log").read_text())
    parts = [list(_split_answer(g)) for g in groups]
    wheel = f"{codec.ids['WHEEL_TORQUE_CMD_0']:03X}#"
    answer = parts[3][1]
    k = next(i for i, line in enumerate(answer) if line.split()[2].startswith(wheel))
    stamp, chan, frame = answer[k].split()
    ident, data = frame.split("#")
    changed = data[:2] + f"{(int(data[2:4], 16) ^ 0x01):02X}" + data[4:]   # torque_0's high byte (DBC)
    answer[k] = f"{stamp} {chan} {ident}#{changed}\n"
    parts[3][1] = []
    parts[4][1] = answer + parts[4][1]
    _write(clean_run, tmp_path / "changed", [h + a for h, a in parts])
    res = replay(tmp_path / "changed")
    assert not res.identical
    assert res.first["t_s"] == pytest.approx(0.3) and res.first["signal"].startswith("WHEEL_TORQUE_CMD_0.")
