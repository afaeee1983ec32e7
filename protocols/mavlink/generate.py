"""Generates the committed Python module of the project MAVLink dialect with pymavlink's mavgen.

It owns the one recipe for ``protocols/mavlink/cubesat.py``: mavgen (Python 3,
wire protocol 2.0, schema validation on) run on ``cubesat.xml`` where it ships,
beside the XML files it includes (development, common, standard, minimal, as
pymavlink 2.4.50 has them), which is the same run as the stock command line
``mavgen.py --lang Python3 --wire-protocol 2.0 --output cubesat.py cubesat.xml``.
The module is committed so run time needs nothing generated;
``tests/unit/test_protocols_mavlink.py`` checks that regenerating gives the same
file.  Run: ``python -m protocols.mavlink.generate [OUTPUT.py]``.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
XML = HERE / "cubesat.xml"
MODULE = HERE / "cubesat.py"
# what cubesat.xml includes, directly or through another include
INCLUDED = ("development.xml", "common.xml", "standard.xml", "minimal.xml")


def generate(out_path: Path = MODULE) -> Path:
    from pymavlink.generator import mavgen

    out_path = Path(out_path)
    with tempfile.TemporaryDirectory() as tmp:
        # mavgen writes its output next to a scratch name: generate aside, then move in
        scratch = Path(tmp) / "cubesat.py"
        opts = mavgen.Opts(str(scratch), wire_protocol="2.0", language="Python3", validate=True)
        if not mavgen.mavgen(opts, [str(XML)]):
            raise RuntimeError(f"mavgen failed on {XML}")
        shutil.copy(scratch, out_path)
    return out_path


if __name__ == "__main__":
    print(generate(Path(sys.argv[1]) if len(sys.argv) > 1 else MODULE))
