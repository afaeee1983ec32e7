"""The import rules of DESIGN.md, checked by import-linter (contracts in pyproject.toml).

The flight software must see the spacecraft only through the wire contract: a
`firmware_sim` module that imports `plant`, `sensors` or `bench` would be flight
code reading the truth, which no real flight computer can.
"""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_import_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    res = subprocess.run([str(lint), "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 broken" in res.stdout, res.stdout


def _in_project_imports(pkg: str) -> set[str]:
    found = set()
    for path in (ROOT / pkg).rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found |= {n.split(".")[0] for n in names}
    return found & {"plant", "sensors", "protocols", "firmware_sim", "bench"}


def test_firmware_imports_only_protocols():
    # an independent check of the most important contract, also catching lazy imports
    # inside functions (which import-linter sees too, but this one needs no tool)
    assert _in_project_imports("firmware_sim") <= {"firmware_sim", "protocols"}


def test_plant_and_protocols_import_nothing_in_project():
    assert _in_project_imports("plant") <= {"plant"}
    assert _in_project_imports("protocols") <= {"protocols"}
    # a device speaks the wire contract: sensors (both directions) may use the codec
    assert _in_project_imports("sensors") <= {"sensors", "plant", "protocols"}
