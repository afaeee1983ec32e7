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


OTHER_PACKAGES = ("plant", "sensors", "protocols", "firmware_sim")


def _private_names_defined(pkg: str) -> set[str]:
    """Private names a package defines: functions, classes, module and instance attributes."""
    names = set()
    for path in (ROOT / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
    return {n for n in names if n.startswith("_") and not n.startswith("__")}


def private_accesses(source: str, foreign: set[str], own: set[str], filename: str = "<src>") -> list[str]:
    """`obj._name` reads and writes (obj not self/cls) and `from pkg import _name` of another
    package's private names: the name is private to a package other than the scanned one
    (`foreign`) and not one the scanned package defines itself (`own`)."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Attribute) and node.attr in foreign and node.attr not in own:
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.append(f"{filename}:{node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in OTHER_PACKAGES:
                found += [f"{filename}:{node.lineno}: from {node.module} import {a.name}"
                          for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    return found


def test_bench_uses_no_private_member_of_another_package():
    # DESIGN.md: the bench composes the layers through their public interfaces (the fast
    # path included); a private member of the plant, a device, the codec or the flight
    # software read from bench/ is a second implementation waiting to drift
    foreign = set().union(*(_private_names_defined(p) for p in OTHER_PACKAGES))
    own = _private_names_defined("bench")
    found = []
    for path in sorted((ROOT / "bench").rglob("*.py")):
        found += private_accesses(path.read_text(), foreign, own, str(path.relative_to(ROOT)))
    assert not found, "\n".join(found)


def test_private_access_scan_finds_what_it_must():
    # the scan itself can fail: each of these is what the fast path used to do
    foreign, own = {"_truth_len", "_serve", "_dry_parts", "_round_half_away"}, {"_source"}
    src = ("n = plant._truth_len\nplant._serve(1, 2.0)\nm = sum(p[0] for p in spec._dry_parts(True))\n"
           "from protocols.can_codec import _round_half_away\n"
           "self._serve(0, 0.0)\nscenario._source = 1\nx = plant.truth_width\n")
    found = private_accesses(src, foreign, own)
    assert sorted(f.split(": ", 1)[1] for f in found) == [
        "from protocols.can_codec import _round_half_away", "plant._serve", "plant._truth_len",
        "spec._dry_parts"], found
