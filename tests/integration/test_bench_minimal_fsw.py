"""The foreign flight software example (examples/minimal_fsw/bdot.py) detumbles the 3U.

It is flown exactly as a user would: `cubesat-bench run ... --fsw "python .../bdot.py --can {can}"`,
hil, over python-can-remote's own server (`--relay can_remote`, the unmodified
`python -m can_remote`), 6dof, 300 s from a 3 deg/s tumble. Reference: the B-dot law
m = -k dB/dt (Stickler & Alfriend 1976) dissipates rotational kinetic energy whenever the
field turns in the body; with the 3U's 0.2 A m^2 torquers in a ~40 uT field the torque is
~8e-6 N m against I ~ 0.04 kg m^2, so a 3 deg/s tumble loses a large part of its rate in a
few hundred seconds (the bundled flight software's detumble needs about as long).
"""

import json
import subprocess
import sys

import can
import cantools
import numpy as np
import pandas as pd
import pytest

from bench.scenario import REPO_ROOT

pytestmark = [pytest.mark.bus, pytest.mark.timeout(180)]

BDOT = REPO_ROOT / "examples" / "minimal_fsw" / "bdot.py"


def test_example_has_no_project_imports():
    """It must know only the DBC and the lockstep rule: python-can, cantools, numpy."""
    imports = {line.split()[1].split(".")[0] for line in BDOT.read_text().splitlines()
               if line.startswith(("import ", "from "))}
    assert imports <= {"argparse", "os", "time", "pathlib", "can", "cantools", "numpy"}


def test_bdot_example_detumbles_over_python_can_remote(tmp_path):
    out = tmp_path / "bdot"
    cmd = [sys.executable, "-m", "bench", "run", "scenarios/quickstart.toml", "--duration", "300", "--out", str(out),
           "--quiet", "--relay", "can_remote", "--set", "output.plots=false",
           "--set", "attitude.w_body_degps=[2.0, -2.0, 1.0]",
           "--fsw", f"{sys.executable} {BDOT} --can {{can}}"]
    res = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=150)
    assert res.returncode == 0, res.stdout + res.stderr + (out / "fsw_stderr.log").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "completed" and summary["fidelity"] == "6dof"
    assert summary["ticks"] == 3000 and summary["missed_ticks"] == 0
    assert summary["lockstep"]["commands_received"] == 3000          # one MTQ_CMD per tick
    assert summary["lockstep"].get("ack_cmd_count_mismatch", 0) == 0  # TICK_ACK.n_cmds = 1
    truth = pd.read_parquet(out / "truth.parquet")
    w_degps = np.degrees(np.linalg.norm(truth[["w_body_radps_x", "w_body_radps_y", "w_body_radps_z"]], axis=1))
    assert w_degps[0] == pytest.approx(3.0, abs=1e-9)
    first, last = w_degps[truth["t_s"] < 30].mean(), w_degps[truth["t_s"] > 270].mean()
    assert last < 0.6 * first
    # the dipoles on the wire: saturated as a vector at the torquers' 0.2 A m^2 (spacecraft/3u.toml)
    db = cantools.database.load_file(str(REPO_ROOT / "protocols" / "cubesat.dbc"))
    mtq = db.get_message_by_name("MTQ_CMD")
    m = np.array([[s["dipole_x"], s["dipole_y"], s["dipole_z"]] for s in
                  (mtq.decode(f.data) for f in can.LogReader(str(out / "can.log")) if f.arbitration_id == mtq.frame_id)])
    assert len(m) == 3000
    assert np.linalg.norm(m, axis=1).max() == pytest.approx(0.2, abs=2e-5)  # 1e-5 A m^2 quantisation
