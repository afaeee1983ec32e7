"""Running a campaign's members on Dask: one task per member, results collected as they end.

By default a `distributed.LocalCluster` sized to the machine: one worker process per core,
one thread each (MuJoCo callbacks are process-wide, so two runs must never share a
process), bound to 127.0.0.1, no dashboard. With `scheduler="tcp://..."` the same tasks
go to an existing cluster (its workers need this package and, for the per-run files,
the campaign folder on a shared file system). At most one task per worker is in
flight, so a worker that has run `recycle_after` members is restarted while idle and
its memory stays bounded however long the campaign. A member that raises, or whose
run ends badly, is a row with its end reason and message; the campaign goes on.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import time
import traceback
from pathlib import Path
from typing import Callable, Iterable

from bench.campaign import results
from bench.campaign.spec import CampaignSpec, Member, member_scenario

# what each --logs level keeps of a run's files (besides row.json)
_KEEP = {"none": (), "summary": ("summary.json", "scenario.json", "fsw_config.json")}
_CLOSE_TIMEOUT_S = 30.0


def run_member(spec: CampaignSpec, member: Member, out: Path) -> dict:
    """Run one member (in a worker, or alone for a rerun) and return its row; never raises."""
    import psutil
    from bench.campaign.applied import Built
    from bench.run.runner import RunOptions, run_scenario
    t0 = time.perf_counter()
    rdir = results.run_dir(out, member.index)
    row = {"index": member.index, "run_seed": member.run_seed, "cell": member.cell, "sampled": member.values,
           "applied": {}, "metrics": {}, "end_reason": "raised", "end_detail": "", "sim_time_s": 0.0}
    try:
        if rdir.exists():  # an interrupted attempt's files must not mix with this one's
            shutil.rmtree(rdir)
        scn = member_scenario(spec, member)
        built = Built(scn)
        row["applied"] = built.applied(member.values)
        del built
        summary = run_scenario(scn, RunOptions(out_dir=rdir, mode=spec.mode, duration_s=spec.duration_s,
                                               quiet=True, report=False))
        row["end_reason"] = summary["end_reason"]
        row["end_detail"] = summary.get("end_detail") or ""
        row["sim_time_s"] = float(summary["sim_time_s"])
        row["metrics"] = {k: _number(v) for k, v in summary.get("metrics", {}).items()}
        _prune(rdir, spec.logs)
    except Exception as err:  # noqa: BLE001 - a member that raises is a row, never a lost campaign
        row["end_reason"], row["end_detail"] = "raised", f"{type(err).__name__}: {err}"
        rdir.mkdir(parents=True, exist_ok=True)
        (rdir / "error.txt").write_text(traceback.format_exc())
    row["wall_time_s"] = time.perf_counter() - t0
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    row["worker_rss_MB"] = psutil.Process().memory_info().rss / 2**20
    return row


def _number(v):
    if isinstance(v, bool) or v is None:
        return float("nan") if v is None else float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _prune(rdir: Path, logs: str) -> None:
    if logs == "full":
        return
    for path in rdir.iterdir():
        if path.name not in _KEEP[logs]:
            shutil.rmtree(path) if path.is_dir() else path.unlink()


# A recycled worker must be back within this, or its cluster closes it for good (distributed's
# default, 15 s, is shorter than a worker's restart on a loaded 2-core machine: the campaign then
# lost a worker and waited out the whole restart timeout)
_LOST_WORKER_TIMEOUT = "300s"


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None):
    """A Client on `scheduler`, or on a LocalCluster of `workers` processes (default: one per
    core), closed on the way out however the campaign ends: workers first, then the client,
    then the scheduler, with distributed's shutdown chatter silenced while it closes."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler, timeout=60)
        try:
            yield client
        finally:
            _close_quietly(client.close, timeout=_CLOSE_TIMEOUT_S)
        return
    n = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.deploy.lost-worker-timeout": _LOST_WORKER_TIMEOUT}):
        # the scheduler's HTTP server (health and metrics routes, no dashboard) on a free
        # loopback port: never the default 8787 another cluster may hold (and a warning)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=40,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
        try:
            client = Client(cluster, timeout=60)
            try:
                yield client
            finally:
                with _shutdown_logs_quiet():
                    _close_local(client, cluster)
        finally:
            with _shutdown_logs_quiet():
                _close_quietly(cluster.close, timeout=_CLOSE_TIMEOUT_S)


_DISTRIBUTED_LOGGERS = ("distributed", "distributed.worker", "distributed.nanny", "distributed.core",
                        "distributed.scheduler", "distributed.comm", "distributed.batched")


def _quiet_distributed_logs() -> None:
    """Raise distributed's loggers to CRITICAL in this worker (sent by Client.run just
    before the cluster closes; the process ends with it): a worker whose heartbeat meets
    the closing scheduler logs an ERROR with a traceback, which at a campaign's normal
    end is only noise."""
    import logging
    for name in _DISTRIBUTED_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL)


@contextlib.contextmanager
def _shutdown_logs_quiet():
    """distributed's loggers at CRITICAL in the bench's process while its cluster closes,
    as they were afterwards."""
    import logging
    loggers = [logging.getLogger(name) for name in _DISTRIBUTED_LOGGERS]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def _close_local(client, cluster) -> None:
    """Close a LocalCluster's workers (their shutdown logs silenced first), then the client;
    the scheduler goes with the cluster, after them."""
    _close_quietly(client.run, _quiet_distributed_logs)
    _close_quietly(cluster.scale, 0)
    deadline = time.monotonic() + _CLOSE_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            if not client.scheduler_info(n_workers=-1)["workers"]:
                break
        except Exception:  # noqa: BLE001 - a scheduler already gone has no workers left
            break
        time.sleep(0.1)
    _close_quietly(client.close, timeout=_CLOSE_TIMEOUT_S)


def _close_quietly(close: Callable, *args, **kwargs) -> None:
    """Run one closing step; a failure to close is said in one line, never a traceback."""
    try:
        close(*args, **kwargs)
    except Exception as err:  # noqa: BLE001 - the campaign's results are already written
        import sys
        print(f"campaign: closing the Dask cluster: {type(err).__name__}: {err}", file=sys.stderr)


def execute(spec: CampaignSpec, members: Iterable[Member], out: Path, *, client=None, quiet: bool = False,
            member_fn: Callable = run_member, on_row: Callable | None = None) -> list[dict]:
    """Run `members` (those without a row yet) and write each row as it arrives."""
    todo = [m for m in members if results.read_row(out, m.index) is None]
    if not todo:
        return []
    if client is None:
        with dask_client(spec.workers, spec.scheduler) as own:
            return _execute(spec, todo, out, own, quiet, member_fn, on_row)
    return _execute(spec, todo, out, client, quiet, member_fn, on_row)


def _execute(spec, todo, out, client, quiet, member_fn, on_row) -> list[dict]:
    from distributed import as_completed
    from tqdm import tqdm
    n_workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
    runs_on: dict[str, int] = {}
    rows = []
    pending = list(todo)

    members_of = {}

    def submit():
        m = pending.pop(0)
        # pure=False: a member is one run, never deduplicated by Dask
        future = client.submit(member_fn, spec, m, out, key=f"member-{m.index}-{time.time_ns()}", pure=False)
        members_of[future.key] = m
        return future

    bar = tqdm(total=len(todo), unit="run", disable=quiet, desc="campaign", smoothing=0.1)
    futures = as_completed([submit() for _ in range(min(n_workers, len(pending)))])
    try:
        for future in futures:
            where = _worker_of(client, future)
            row = _row_of(future, members_of[future.key])
            results.write_json_atomic(results.run_dir(out, row["index"]) / "row.json", row)
            rows.append(row)
            if on_row is not None:
                on_row(row)
            bar.update(1)
            bar.set_postfix_str(f"last: run {row['index']} {row['end_reason']}")
            if where is not None:
                runs_on[where] = runs_on.get(where, 0) + 1
                if runs_on[where] >= spec.recycle_after and not spec.scheduler:
                    _recycle(client, where)
                    runs_on[where] = 0
            if pending:
                futures.add(submit())
    finally:
        bar.close()
    return rows


def _row_of(future, member: Member) -> dict:
    """The member's row, or a row saying why the task itself failed (the worker died, the
    member function raised): the campaign goes on either way."""
    try:
        return future.result()
    except Exception as err:  # noqa: BLE001 - a lost task is a row, never a lost campaign
        reason = "worker_lost" if type(err).__name__ == "KilledWorker" else "raised"
        return {"index": member.index, "run_seed": member.run_seed, "cell": member.cell, "sampled": member.values,
                "applied": {}, "metrics": {}, "end_reason": reason, "end_detail": f"{type(err).__name__}: {err}",
                "sim_time_s": 0.0, "wall_time_s": float("nan"), "worker": "", "worker_rss_MB": float("nan")}
    finally:
        future.release()


def _worker_of(client, future) -> str | None:
    try:
        who = client.who_has([future]).get(future.key, ())
        return next(iter(who), None)
    except Exception:  # noqa: BLE001 - recycling is best effort, results are not
        return None


def _recycle(client, address: str) -> None:
    """Restart one idle worker (a fresh process: bounded memory)."""
    try:
        if client.processing([address]).get(address):
            return
        client.restart_workers([address], timeout=120)
    except Exception:  # noqa: BLE001 - a worker that cannot restart keeps running
        pass


# ------------------------------------------------------------------------------ a whole campaign

def run_campaign(spec: CampaignSpec, *, client=None, quiet: bool = False, member_fn: Callable = run_member,
                 indices: Iterable[int] | None = None, report: bool = True):
    """Prepare (refusing a bad campaign before any run), write or check the manifest, run the
    members without a row (all, or `indices`), write runs.parquet (also when interrupted),
    the report and the expectations. Returns (plan, table, verdicts)."""
    from bench.campaign.applied import reads_back
    from bench.campaign.report import build_report, evaluate, write_junit
    from bench.campaign.spec import prepare
    plan = prepare(spec)
    out = Path(spec.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results.write_manifest(out, plan, {d.key: reads_back(d.key) for d in spec.dispersions})
    wanted = plan.members if indices is None else [plan.members[i] for i in indices]
    all_indices = [m.index for m in plan.members]
    try:
        execute(spec, wanted, out, client=client, quiet=quiet, member_fn=member_fn)
    finally:
        table = results.write_table(out, all_indices)
    verdicts = evaluate(table, spec.expectations, len(plan.members))
    if spec.expectations:
        write_junit(out / "expectations.xml", verdicts, suite=f"campaign {spec.name}")
    if report:
        try:
            build_report(out)
        except Exception as err:  # noqa: BLE001 - a failed plot must not lose the campaign's table
            (out / "report_error.txt").write_text(f"{type(err).__name__}: {err}\n{traceback.format_exc()}")
    return plan, table, verdicts


def rerun(out: Path, index: int, rerun_out: Path | None = None) -> tuple[dict, dict, list[str]]:
    """Run member `index` of the campaign in `out` alone, in this process, into
    `rerun_out` (default DIR/rerun/i); returns (campaign row, new row, differing columns)."""
    from bench.campaign.spec import CampaignError, CampaignSpec as Spec, KeyResolver, load_base, member_of
    manifest = results.read_manifest(out)
    spec = Spec.from_dict(manifest["campaign"], out)
    recorded = next((m for m in manifest["members"] if m["index"] == index), None)
    if recorded is None:
        raise CampaignError(f"--index {index}: the campaign has members 0..{len(manifest['members']) - 1}")
    old = results.read_row(out, index)
    if old is None:
        raise CampaignError(f"--index {index}: member {index} has not finished in {out} — resume the campaign first")
    member = member_of(spec, KeyResolver(load_base(spec)), manifest["nominal"], index)
    if member.run_seed != recorded["run_seed"] or list(member.overrides) != recorded["overrides"]:
        raise CampaignError(f"--index {index}: the member drawn now differs from the manifest's (the scenario "
                            "or its files changed since the campaign ran)")
    target = Path(rerun_out) if rerun_out is not None else Path(out) / "rerun"
    if target.resolve() == Path(out).resolve():
        raise CampaignError(f"--out {target}: a rerun must not write over the campaign's own runs — give "
                            "another folder (default DIR/rerun)")
    # the rerun writes under target/runs/i, as the campaign did under out/runs/i
    new = run_member(spec, member, target)
    return old, new, results.row_differences(old, new)
