"""Spacecraft specs that cannot fly are refused by name; the exported MJCF is MuJoCo's.

References: plant/spacecraft.py's contract (an unknown key, a non-physical value or a
bad vector is refused with its key path named, SpecError); spacecraft/3u.toml (3
wheels on hinges, one free body, 3 motor actuators, mass 3.828 kg dry (wheels and
panels included, seed 000 App. B5.2) + 0.17202 kg propellant (seed 000 §4.3)); MuJoCo's
own compiler (mujoco.MjModel.from_xml_path) as the judge of the exported file.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from plant.spacecraft import SpecError, load_spacecraft

ROOT = Path(__file__).resolve().parents[2]
SPEC_TOML = ROOT / "spacecraft" / "3u.toml"


def _write_variant(tmp_path, edit) -> Path:
    data = tomllib.loads(SPEC_TOML.read_text())
    edit(data)
    lines = []

    def emit(table, prefix):
        scalars = {k: v for k, v in table.items() if not isinstance(v, (dict, list)) or
                   (isinstance(v, list) and not (v and isinstance(v[0], dict)))}
        if prefix:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml(v)}")
        for k, v in table.items():
            if isinstance(v, dict):
                emit(v, f"{prefix}.{k}" if prefix else k)
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines.append(f"[[{prefix + '.' if prefix else ''}{k}]]")
                    for kk, vv in item.items():
                        lines.append(f"{kk} = {_toml(vv)}")
    emit(data, "")
    path = tmp_path / "variant.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def test_the_round_trip_writer_keeps_a_valid_spec(tmp_path):
    """The helper itself: an unedited copy loads and equals the original spec."""
    copy = load_spacecraft(_write_variant(tmp_path, lambda d: None))
    assert copy == load_spacecraft(SPEC_TOML)


@pytest.mark.parametrize("edit, key_path", [
    (lambda d: d["wheels"][1].update(max_torq_Nm=1e-3), "wheels.1.max_torq_Nm"),
    (lambda d: d["bus"].update(dry_mass_kg=-3.8), "bus.dry_mass_kg"),
    (lambda d: d["plates"][0].update(normal=[0.0, 0.0, 0.0]), "plates.0.normal"),
    (lambda d: d["thrusters"][0].update(propellant_kg=-0.1), "thrusters.0.propellant_kg"),
    (lambda d: d.update(colour="red"), "colour"),
])
def test_bad_spec_is_refused_with_its_key_path(tmp_path, edit, key_path):
    path = _write_variant(tmp_path, edit)
    with pytest.raises(SpecError) as exc:
        load_spacecraft(path)
    msg = str(exc.value)
    assert str(path) in msg
    assert any(line.strip().startswith(key_path + ":") for line in msg.splitlines()), msg


def test_model_export_cli_writes_an_mjcf_that_mujoco_loads(tmp_path):
    out = tmp_path / "model.xml"
    proc = subprocess.run([sys.executable, "-m", "bench", "model", str(SPEC_TOML), "--export", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    spec = load_spacecraft(SPEC_TOML)
    names = [m.body(i).name for i in range(m.nbody)]
    assert names == ["world", "spacecraft"] + [f"wheel_{w.name}" for w in spec.wheels]
    assert m.njnt == 1 + len(spec.wheels)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert all(m.jnt_type[1:] == mujoco.mjtJoint.mjJNT_HINGE)
    assert m.nu == len(spec.wheels)
    for k, w in enumerate(spec.wheels):
        np.testing.assert_allclose(m.jnt_axis[1 + k], w.axis, atol=1e-12)
        np.testing.assert_allclose(m.actuator_ctrlrange[k], [-w.max_torque_Nm, w.max_torque_Nm])
    mass, _, _ = spec.mass_properties()
    assert m.body_subtreemass[1] == pytest.approx(mass, rel=1e-12)
    # seed 000's 3.828 kg dry mass is the whole vehicle (wheels and panels are in it)
    assert mass == pytest.approx(3.828 + 0.17202, rel=1e-12)
    assert "wrote" in proc.stdout and "3 wheels" in proc.stdout
