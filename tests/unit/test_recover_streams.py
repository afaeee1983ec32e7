"""What a killed run leaves is made readable: Arrow streams cut anywhere, a half-written can.log.

A `RowLog` is written as a run writes it (256-row batches) and abandoned without `close()`,
as a SIGKILL leaves it; the stream is then cut at chosen byte counts. Reference: the rows
appended (t_s = 0.1 k), so the recovered table must hold exactly the complete batches,
and the values must be those written.
"""

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import can

from bench.outputs.recover import NotARunDirectory, recover_run
from firmware_sim.log import RowLog, finish_stream, recover_stream


def _abandoned_log(path, n_rows: int, batch_rows: int = 256, flush_s: float = float("inf")) -> RowLog:
    log = RowLog(path, batch_rows=batch_rows, flush_s=flush_s)   # by count only, unless a test asks
    for k in range(n_rows):
        log.append({"tick": k, "t_s": 0.1 * k, "w_body_radps_x": 1e-3 * k})
    return log   # neither flushed nor closed: the rows of the last partial batch are lost


def test_abandoned_stream_keeps_every_complete_batch(tmp_path):
    _abandoned_log(tmp_path / "truth.parquet", 700)
    got = recover_stream(tmp_path / "truth.arrows", tmp_path / "truth.parquet")
    assert got.rows == 512 and not got.cut_short
    table = pq.read_table(tmp_path / "truth.parquet")
    assert table.column("tick").to_pylist() == list(range(512))
    assert table.column("t_s")[-1].as_py() == pytest.approx(51.1, abs=1e-12)
    assert not (tmp_path / "truth.arrows").exists()


def test_stream_cut_inside_a_batch_drops_that_batch_only(tmp_path):
    _abandoned_log(tmp_path / "fsw.parquet", 768)
    stream = tmp_path / "fsw.arrows"
    data = stream.read_bytes()
    stream.write_bytes(data[:-100])   # the third batch loses its tail
    got = recover_stream(stream, tmp_path / "fsw.parquet")
    assert got.rows == 512 and got.cut_short
    assert pq.read_table(tmp_path / "fsw.parquet").column("tick")[-1].as_py() == 511


def test_stream_without_a_complete_schema_is_left_and_said(tmp_path):
    _abandoned_log(tmp_path / "truth.parquet", 300)
    stream = tmp_path / "truth.arrows"
    stream.write_bytes(stream.read_bytes()[:20])
    got = recover_stream(stream, tmp_path / "truth.parquet")
    assert got.parquet is None and "schema" in got.problem
    assert stream.exists() and not (tmp_path / "truth.parquet").exists()
    assert finish_stream(stream, tmp_path / "truth.parquet") is None


def _killed_run_dir(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "scenario.json").write_text(json.dumps({"run": {"name": "quickstart", "seed": 7, "mode": "direct"}}))
    _abandoned_log(out / "truth.parquet", 600)
    (out / "can.log").write_text("(0.000000) can0 010#0102\n(0.100000) can0 010#0304\n(0.200000) can0 01")
    return out


def test_recover_run_writes_a_killed_summary_and_readable_files(tmp_path):
    out = _killed_run_dir(tmp_path)
    rec = recover_run(out)
    assert rec.summary_written and rec.end_reason == "killed"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "killed"
    assert summary["scenario"] == "quickstart" and summary["seed"] == 7
    assert summary["truth_rows"] == 512 and summary["last_truth_tick"] == 511
    assert summary["sim_time_s"] == pytest.approx(51.1, abs=1e-12)
    assert summary["recovered"]["truth.parquet"] == {"from": "truth.arrows", "rows": 512, "cut_short": False}
    assert summary["can_frames"] == 2
    assert [m.arbitration_id for m in can.LogReader(str(out / "can.log"))] == [0x10, 0x10]
    # no flight-software log was ever started: an empty, readable table
    assert pq.read_table(out / "fsw.parquet").num_rows == 0


def test_recover_run_keeps_an_existing_summary(tmp_path):
    out = _killed_run_dir(tmp_path)
    (out / "summary.json").write_text(json.dumps({"end_reason": "interrupted"}))
    rec = recover_run(out)
    assert not rec.summary_written and rec.end_reason == "interrupted"
    assert json.loads((out / "summary.json").read_text()) == {"end_reason": "interrupted"}
    assert pq.read_table(out / "truth.parquet").num_rows == 512   # the stream is converted all the same


def test_recover_run_refuses_a_directory_that_is_not_a_run(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(NotARunDirectory, match="not a run's output directory"):
        recover_run(tmp_path)


def test_recover_cli_exit_codes(tmp_path, capsys):
    from bench.cli.main import main
    out = _killed_run_dir(tmp_path)
    assert main(["recover", str(out)]) == 0
    assert "end_reason killed" in capsys.readouterr().out
    assert main(["recover", str(tmp_path / "missing")]) == 2
    assert "not a run's output directory" in capsys.readouterr().err


def test_clean_close_still_gives_every_row(tmp_path):
    log = _abandoned_log(tmp_path / "t.parquet", 300)
    assert log.close() == tmp_path / "t.parquet"
    assert pq.read_table(tmp_path / "t.parquet").num_rows == 300
    assert pa.types.is_floating(pq.read_table(tmp_path / "t.parquet").schema.field("t_s").type)


def test_slow_log_reaches_disk_by_wall_time(tmp_path):
    """A log whose rows come slower than its batch (flush_s = 0: every row is due) loses
    nothing of what was appended when abandoned; and the Parquet written from many small
    batches is byte-identical to the one written from one batch (recover_stream writes one
    chunk per column), so wall-time flushes never change a run's outputs."""
    (tmp_path / "a").mkdir()
    _abandoned_log(tmp_path / "a" / "fsw.parquet", 300, flush_s=0.0)
    got = recover_stream(tmp_path / "a" / "fsw.arrows", tmp_path / "a" / "fsw.parquet")
    assert got.rows == 300
    (tmp_path / "b").mkdir()
    log = RowLog(tmp_path / "b" / "fsw.parquet", batch_rows=1000, flush_s=float("inf"))
    for k in range(300):
        log.append({"tick": k, "t_s": 0.1 * k, "w_body_radps_x": 1e-3 * k})
    log.close()
    assert (tmp_path / "a" / "fsw.parquet").read_bytes() == (tmp_path / "b" / "fsw.parquet").read_bytes()
