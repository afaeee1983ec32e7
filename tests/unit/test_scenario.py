"""Scenario files: the quickstart loads as written, bad files are refused naming the key.

References: the values written in scenarios/quickstart.toml and docs/scenarios.md (the
schema's own specification); Kepler's third law T = 2 pi sqrt(a^3/mu) and the
conic radii r_p = a(1-e), r_a = a(1+e) (Bate, Mueller & White 1971, ch. 1); WGS-84 equatorial radius 6378.137 km (NIMA TR8350.2); the Cartesian state of seed
extract 000, Table 5 derived state.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from bench.scenario import (
    R_EARTH_EQ_KM,
    ScenarioError,
    load_scenario,
    schema_key_paths,
    validate_scenario,
)

REPO = Path(__file__).resolve().parents[2]
QUICKSTART = REPO / "scenarios" / "quickstart.toml"
MU = 3.986004418e14


@pytest.fixture
def quickstart(tmp_path: Path) -> Path:
    """The quickstart beside its own spacecraft file, so the test checks the scenario
    schema alone, not the shipped spacecraft spec (resolution beside the scenario wins)."""
    (tmp_path / "spacecraft").mkdir()
    (tmp_path / "spacecraft" / "3u.toml").write_text('name = "test 3U"\n')
    target = tmp_path / "quickstart.toml"
    shutil.copy(QUICKSTART, target)
    return target


MINIMAL = """
[run]
name = "t"
duration_s = 100.0
seed = 3

[epoch]
utc = "2025-03-20T12:00:00Z"

[orbit]
altitude_km = 400.0
inclination_deg = 51.64

[spacecraft]
file = "sc.toml"
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    (tmp_path / "sc.toml").write_text('name = "sc"\n')
    path = tmp_path / name
    path.write_text(text)
    return path


def problems_of(path: Path, overrides=()) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides)
    return [str(p) for p in info.value.problems]


def only(problems: list[str], key_path: str) -> str:
    hits = [p for p in problems if p.startswith(key_path + ":")]
    assert hits, f"no problem names {key_path}: {problems}"
    return hits[0]


# ------------------------------------------------------------------ the quickstart

def test_quickstart_values(quickstart: Path):
    """Values as written in scenarios/quickstart.toml; a = R_E + 400 km with WGS-84 R_E;
    two orbits by Kepler's third law within 0.1 %."""
    s = load_scenario(quickstart)
    assert s.run.name == "quickstart"
    assert (s.run.seed, s.run.tick_hz, s.run.mode, s.run.fidelity, s.run.transport) == (1, 10.0, "hil", "6dof", "auto")
    assert s.run.realtime_factor is None
    assert s.fsw.mode_sequence == ["detumble", "sun_point", "nominal"]
    assert s.fsw.command is None and s.fsw.mavlink_url == "udp:127.0.0.1:14550"
    el = s.orbit.elements()
    assert el.a_m == pytest.approx((R_EARTH_EQ_KM + 400.0) * 1e3, abs=1e-6)
    assert el.e == 0.0
    assert math.degrees(el.i_rad) == pytest.approx(51.64, abs=1e-12)
    period_s = 2 * math.pi * math.sqrt(el.a_m ** 3 / MU)
    assert s.run.duration_s / period_s == pytest.approx(2.0, rel=1e-3)
    assert math.sqrt(sum(w * w for w in s.attitude.w_body_degps)) == pytest.approx(3.905, abs=1e-3)
    env = s.environment
    assert (env.f107_sfu, env.f107a_sfu, env.ap, env.atmosphere, env.gravity, env.zonal_degree) == \
        (150.0, 150.0, 15.0, "msis", "zonal", 6)
    assert s.sensors.gps.params == "sgr05u" and s.sensors.gps.rate_hz == 1.0
    assert s.sensors.fss.enabled is False and s.sensors.imu.enabled is True
    assert s.actuators.thruster.thrust_noise_frac == pytest.approx(0.002)  # seed 000, +-0.2 %
    assert s.epoch.datetime_utc.isoformat() == "2025-03-20T12:00:00+00:00"
    assert Path(s.spacecraft.file) == (quickstart.parent / "spacecraft" / "3u.toml").resolve()
    assert s.source == quickstart.resolve()


def test_quickstart_in_place_when_spacecraft_exists():
    """The shipped quickstart resolves spacecraft/3u.toml from the repository root."""
    if not (REPO / "spacecraft" / "3u.toml").is_file():
        pytest.skip("spacecraft/3u.toml not written yet")
    s = load_scenario(QUICKSTART)
    assert Path(s.spacecraft.file) == (REPO / "spacecraft" / "3u.toml").resolve()


def test_every_key_is_documented():
    """docs/scenarios.md documents every key of the schema (the schema's specification)."""
    text = (REPO / "docs" / "scenarios.md").read_text()
    missing = [k for k in schema_key_paths() if f"`{k.rsplit('.', 1)[-1]}`" not in text]
    assert missing == []


# ------------------------------------------------------------------ refused files

def test_unknown_key_with_unit_suggestion(tmp_path: Path):
    """A wrong unit suffix is an unknown key, with the right spelling suggested."""
    p = write(tmp_path, MINIMAL.replace("altitude_km = 400.0", "altitude_m = 400000.0"))
    problems = problems_of(p)
    msg = only(problems, "orbit.altitude_m")
    assert "did you mean altitude_km?" in msg and "km" in msg


def test_unknown_device_rejected(tmp_path: Path):
    """Sensor devices are a closed set; a synonym is pointed at the schema's name."""
    p = write(tmp_path, MINIMAL + "\n[sensors.gyro]\nrate_hz = 10.0\n")
    assert "did you mean imu?" in only(problems_of(p), "sensors.gyro")


def test_wrong_type(tmp_path: Path):
    """A quoted number is not a number (strict types), and a boolean is not an integer."""
    p = write(tmp_path, MINIMAL.replace("duration_s = 100.0", 'duration_s = "100"').replace("seed = 3", "seed = true"))
    problems = problems_of(p)
    assert len(problems) == 2  # every problem is reported at once
    assert "expected a number in seconds" in only(problems, "run.duration_s")
    assert "expected an integer" in only(problems, "run.seed")


def test_value_out_of_range(tmp_path: Path):
    """Inclination is 0..180 deg (definition of the Keplerian inclination)."""
    p = write(tmp_path, MINIMAL.replace("inclination_deg = 51.64", "inclination_deg = 200.0"))
    assert "<= 180" in only(problems_of(p), "orbit.inclination_deg")


def test_both_orbit_forms(tmp_path: Path):
    """Keplerian and Cartesian together are ambiguous: exactly one form."""
    p = write(tmp_path, MINIMAL.replace("[orbit]", "[orbit]\nr_eci_m = [7.0e6, 0.0, 0.0]\nv_eci_mps = [0.0, 7.5e3, 0.0]"))
    msg = only(problems_of(p), "orbit")
    assert "both" in msg and "r_eci_m" in msg and "altitude_km" in msg


def test_cartesian_state_and_units(tmp_path: Path):
    """Seed extract 000's Table 5 state (km, km/s) loads when given in m and m/s, and is
    refused, naming the key, when left in km (inside the Earth)."""
    kepler = "altitude_km = 400.0\ninclination_deg = 51.64"
    good = MINIMAL.replace(kepler, "r_eci_m = [5356261.0, 1948983.0, 3310326.0]\n"
                                   "v_eci_mps = [-4476.052, 4317.133, 4680.555]")
    s = load_scenario(write(tmp_path, good))
    assert s.orbit.elements() is None
    assert math.dist(s.orbit.r_eci_m, (0, 0, 0)) - R_EARTH_EQ_KM * 1e3 == pytest.approx(213.25e3, abs=0.1e3)
    bad = MINIMAL.replace(kepler, "r_eci_m = [5356.261, 1948.983, 3310.326]\nv_eci_mps = [-4476.052, 4317.133, 4680.555]")
    assert "inside the Earth" in only(problems_of(write(tmp_path, bad)), "orbit.r_eci_m")


def test_perigee_apogee_elements(tmp_path: Path):
    """a = R_E + (h_p + h_a)/2, e = (r_a - r_p)/(r_a + r_p) (conic radii), with
    seed extract 000's target orbit 210.44 km x 239.49 km."""
    p = write(tmp_path, MINIMAL.replace("altitude_km = 400.0", "perigee_altitude_km = 210.44\napogee_altitude_km = 239.49"))
    el = load_scenario(p).orbit.elements()
    r_p, r_a = (R_EARTH_EQ_KM + 210.44) * 1e3, (R_EARTH_EQ_KM + 239.49) * 1e3
    assert el.a_m * (1 - el.e) == pytest.approx(r_p, abs=1e-6)
    assert el.a_m * (1 + el.e) == pytest.approx(r_a, abs=1e-6)
    assert el.e == pytest.approx(0.0022, abs=1e-4)  # seed extract 000 Table 5: e = 0.0022


def test_missing_spacecraft_file(tmp_path: Path):
    """A referenced file must exist (relative to the scenario or the repository root)."""
    p = write(tmp_path, MINIMAL.replace('file = "sc.toml"', 'file = "no/such/spacecraft.toml"'))
    msg = only(problems_of(p), "spacecraft.file")
    assert "not found" in msg and "no/such/spacecraft.toml" in msg


@pytest.mark.parametrize("utc, words", [
    ('"2025-13-45T00:00:00Z"', "not an ISO 8601"),
    ('"2025-03-20T12:00:00"', "no time zone"),
    ('"2031-01-01T00:00:00Z"', "validity of WMM2025"),  # WMM2025 valid 2025.0-2030.0
])
def test_bad_epoch(tmp_path: Path, utc: str, words: str):
    """Epochs are ISO 8601 with a zone, and inside the geomagnetic model's validity."""
    p = write(tmp_path, MINIMAL.replace('"2025-03-20T12:00:00Z"', utc))
    assert words in only(problems_of(p), "epoch.utc")


def test_toml_datetime_epoch(tmp_path: Path):
    """An unquoted TOML offset date-time (RFC 3339) is accepted and normalised to Z."""
    p = write(tmp_path, MINIMAL.replace('"2025-03-20T12:00:00Z"', "2025-03-20T14:00:00+02:00"))
    assert load_scenario(p).epoch.utc == "2025-03-20T12:00:00Z"


def test_transport_and_mode(tmp_path: Path):
    """Transport is a python-can interface name (python-can's VALID_INTERFACES)."""
    p = write(tmp_path, MINIMAL.replace('seed = 3', 'seed = 3\ntransport = "socketcam:vcan0"'))
    assert "did you mean 'socketcan'" in only(problems_of(p), "run.transport")
    p = write(tmp_path, MINIMAL.replace('seed = 3', 'seed = 3\nmode = "direct"\ntransport = "socketcan:vcan0"'))
    assert "ignored" in only(problems_of(p), "run.transport")


def test_rate_must_divide_tick(tmp_path: Path):
    """Samples fall on ticks: 3 Hz does not divide the 10 Hz default tick."""
    p = write(tmp_path, MINIMAL + "\n[sensors.gps]\nrate_hz = 3.0\n")
    assert "does not divide" in only(problems_of(p), "sensors.gps.rate_hz")


def test_burn_needs_one_start(tmp_path: Path):
    """A burn starts at a time or at an argument of latitude (seed thesis 001's centring)."""
    burns = ('\n[fsw]\nmode_sequence = ["nominal", "manoeuvre"]\n[[fsw.burns]]\nstart_s = 10.0\n'
             'true_latitude_deg = 90.0\nduration_s = 5.0\nthrust_N = 0.25\nkind = "raan"\ndirection = "normal"\n')
    assert "exactly one of start_s" in only(problems_of(write(tmp_path, MINIMAL + burns)), "fsw.burns.0")
    ok = load_scenario(write(tmp_path, MINIMAL + burns.replace("start_s = 10.0\n", "")))
    assert ok.fsw.burns[0].true_latitude_deg == 90.0 and ok.fsw.burns[0].thrust_N == 0.25


def test_quaternion_must_be_unit(tmp_path: Path):
    """q_ib is a unit quaternion; a rounded one is accepted and normalised exactly."""
    p = write(tmp_path, MINIMAL + "\n[attitude]\nq_ib = [1.0, 1.0, 0.0, 0.0]\n")
    assert "unit quaternion" in only(problems_of(p), "attitude.q_ib")
    s = load_scenario(write(tmp_path, MINIMAL + "\n[attitude]\nq_ib = [0.7071, 0.7071, 0.0, 0.0]\n"))
    assert math.hypot(*s.attitude.q_ib_unit) == pytest.approx(1.0, abs=1e-15)


# ------------------------------------------------------------------ overrides

def test_bad_set_path(quickstart: Path):
    """An override of a key that is not in the schema names it, with a suggestion."""
    msg = only(problems_of(quickstart, ["orbit.inclination=10"]), "orbit.inclination")
    assert "did you mean orbit.inclination_deg?" in msg
    assert "no key 'warp'" in only(problems_of(quickstart, ["run.warp.speed=9"]), "run.warp.speed")


def test_bad_set_value_type(quickstart: Path):
    """A --set value that is not a TOML literal stays a string and fails the type check,
    naming the key and the --set it came from."""
    msg = only(problems_of(quickstart, ["run.seed=one"]), "run.seed")
    assert "expected an integer" in msg and "--set run.seed=one" in msg


def test_overrides_change_exactly_the_named_value(quickstart: Path):
    """Every value but the overridden ones is unchanged (compared over the whole dict)."""
    base = load_scenario(quickstart).to_dict()
    sets = ["orbit.inclination_deg=97.4", "sensors.gps.rate_hz=2", 'run.mode="inprocess"',
            "attitude.w_body_degps=[0.0, 0.0, 1.0]", "fsw.gains.attitude.kp=0.02"]
    changed = load_scenario(quickstart, sets).to_dict()

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    a, b = flat(base), flat(changed)
    diff = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    assert diff == {"orbit.inclination_deg", "sensors.gps.rate_hz", "run.mode",
                    "attitude.w_body_degps", "fsw.gains.attitude.kp"}
    assert b["orbit.inclination_deg"] == 97.4 and b["sensors.gps.rate_hz"] == 2.0
    assert b["attitude.w_body_degps"] == [0.0, 0.0, 1.0] and b["fsw.gains.attitude.kp"] == 0.02


def test_empty_set_removes_a_key(quickstart: Path):
    """An empty --set value removes the key, so the orbit form can be switched; the new
    ellipse has r_p = a(1-e) (conic radii)."""
    s = load_scenario(quickstart, ["orbit.altitude_km=", "orbit.a_km=7000", "orbit.e=0.01"])
    el = s.orbit.elements()
    assert s.orbit.altitude_km is None
    assert el.a_m * (1 - el.e) == pytest.approx(6930e3, abs=1e-6)
    assert "exactly one way" in only(problems_of(quickstart, ["orbit.a_km=7000"]), "orbit")


# ------------------------------------------------------------------ hash

def test_scenario_hash_is_stable(tmp_path: Path, quickstart: Path):
    """Same meaning -> same hash (key order, defaults written out); a different seed or
    spacecraft file content -> a different hash. The value is a SHA-256 hex digest."""
    h = load_scenario(quickstart).scenario_hash()
    assert len(h) == 64 and int(h, 16) >= 0
    assert load_scenario(quickstart).scenario_hash() == h
    a = load_scenario(write(tmp_path, MINIMAL, "a.toml"))
    reordered = MINIMAL.replace("seed = 3\n", "").replace('name = "t"', 'seed = 3\nname = "t"\nfidelity = "6dof"')
    b = load_scenario(write(tmp_path, reordered, "b.toml"))
    assert a.scenario_hash() == b.scenario_hash()
    assert load_scenario(tmp_path / "a.toml", ["run.seed=4"]).scenario_hash() != a.scenario_hash()
    h_a = a.scenario_hash()
    (tmp_path / "sc.toml").write_text('name = "changed"\n')
    assert a.scenario_hash() == h_a  # the content as loaded, not as it is now
    assert validate_scenario(
        {"run": {"name": "t", "duration_s": 100.0, "seed": 3}, "epoch": {"utc": "2025-03-20T12:00:00Z"},
         "orbit": {"altitude_km": 400.0, "inclination_deg": 51.64}, "spacecraft": {"file": "sc.toml"}},
        scenario_dir=tmp_path).scenario_hash() != a.scenario_hash()


def test_every_checked_gain_reaches_the_flight_software():
    """The gains the scenario checks (bench.scenario.fsw, with their ranges) are exactly
    those the build turns into flight-software configuration (bench.run.build.GAIN_FIELDS):
    a gain accepted but never applied would be a silent no-op, and a campaign dispersing it
    would read back nothing."""
    from bench.run.build import GAIN_FIELDS
    from bench.scenario.fsw import _GAINS
    assert {f"{g}.{k}" for g, keys in _GAINS.items() for k in keys} == set(GAIN_FIELDS)
