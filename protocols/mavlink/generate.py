"""Generates the committed Python module of the project MAVLink dialect with pymavlink's mavgen.

It owns the one recipe for ``protocols/mavlink/cubesat.py``: copy
``cubesat.xml`` next to the ``common.xml`` (and the files it includes) shipped
with the pinned pymavlink, run mavgen (Python 3, wire protocol 2.0, schema
validation on) and write the result.  The module is committed so run time
needs nothing generated; ``tests/unit/test_protocols_mavlink.py`` checks that
regenerating gives the same file.  Run: ``python -m protocols.mavlink.generate``.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
XML = HERE / "cubesat.xml"
MODULE = HERE / "cubesat.py"


def generate(out_path: Path = MODULE) -> Path:
    import pymavlink
    from pymavlink.generator import mavgen

    shipped = Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(shipped / name, tmp / name)
        shutil.copy(XML, tmp / XML.name)
        opts = mavgen.Opts(str(tmp / "cubesat.py"), wire_protocol="2.0", language="Python3",
                           validate=True)
        if not mavgen.mavgen(opts, [str(tmp / XML.name)]):
            raise RuntimeError("mavgen failed on cubesat.xml")
        shutil.copy(tmp / "cubesat.py", out_path)
    return out_path


if __name__ == "__main__":
    print(generate())
