"""A campaign on its own LocalCluster ends without a word from Dask on stderr.

Reference: what a user sees at a normal campaign end must be the bench's own output
only. Before the fix, closing the cluster could print distributed's "Failed to
communicate with scheduler during heartbeat" at ERROR with a traceback, and
recycling a worker on a loaded machine printed restart_workers' TimeoutError with
its traceback (the cluster had closed the restarting worker for good after 15 s).
Here a 2-member campaign runs in a fresh interpreter, each worker recycled after
every member (the restart path), and its stderr must hold no "Traceback" and no
"ERROR"; both members must complete, each on a worker of its own cluster.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from bench.scenario import REPO_ROOT

pytestmark = pytest.mark.bus   # starts worker processes

SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path

    from bench.campaign.execute import run_campaign
    from bench.campaign.spec import build_spec
    from bench.scenario import REPO_ROOT

    if __name__ == "__main__":
        spec = build_spec(REPO_ROOT / "scenarios" / "seed001_raan_electric.toml", out=sys.argv[1], runs=2,
                          seed=5, duration_s=5.0, workers=2, recycle_after=1, logs="none")
        plan, table, verdicts = run_campaign(spec, quiet=True, report=False)
        print(json.dumps({"end_reason": list(table["end_reason"]), "worker": list(table["worker"])}))
""")


def test_campaign_on_its_own_cluster_prints_no_traceback(tmp_path):
    script = tmp_path / "campaign_shutdown.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "campaign")], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=540)
    finally:
        if proc.poll() is None:   # its workers are in its session: end them with it
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 0, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert "ERROR" not in err, err[-3000:]
    assert "already in use" not in err, err[-3000:]   # never the default port another cluster holds
    result = json.loads(out.strip().splitlines()[-1])
    assert result["end_reason"] == ["completed", "completed"], result
    assert all(result["worker"]), result
