"""A plant whose state goes non-finite ends the run as `plant_diverged`, in every mode.

Before, a NaN state made the environment refresh ask for a cache it could never settle on
(`Plant._serve` looping at 100 % CPU, deaf to SIGINT). The divergence is made here the way
it happens mid-run (a state corrupted after some ticks: NaN written into MuJoCo's qvel, or
into the orbit fidelity's state), so that the scenario loader's checks of the start values
are not what stops it. Reference values: the tick the NaN is written at (the step of that
tick must raise), and the truth fields a NaN body rate reaches within one RK4 step (the
attitude, hence the CoM position and velocity of the 3U, whose CoM is off the body origin).
"""

import json

import numpy as np
import pandas as pd
import pytest

import bench.run.runner as runner
from bench.run.build import build_plant, spacecraft_of
from bench.scenario import REPO_ROOT, load_scenario
from bench.testing import run_bench
from plant import forces
from plant.plant import Plant, PlantDiverged

QUICKSTART = REPO_ROOT / "scenarios" / "quickstart.toml"
NAN_AT_TICK = 150


def _plant(fidelity: str = "6dof") -> Plant:
    scn = load_scenario(QUICKSTART, [f'run.fidelity="{fidelity}"'])
    return build_plant(scn, spacecraft_of(scn))


def test_nan_body_rate_raises_at_its_tick_naming_the_state():
    plant = _plant()
    for _ in range(5):
        plant.step()
    plant._qvel[3] = np.nan   # body rate x
    with pytest.raises(PlantDiverged) as err:
        plant.step()
    assert err.value.tick == 5
    assert err.value.t_s == pytest.approx(0.5)
    for name in ("w_body_radps", "q_ib", "r_eci_m", "v_eci_mps"):
        assert name in err.value.state
    assert "qvel[3] (body rate)" in err.value.state
    assert plant.P[forces.MAGIC] == forces.MAGIC_VALUE   # no automatic reset: the block is kept


def test_huge_body_rate_is_caught_by_mujocos_limit():
    plant = _plant()
    plant._qvel[4] = 1e12   # rad/s: beyond mjMAXVAL (1e10), finite
    with pytest.raises(PlantDiverged) as err:
        plant.step()
    assert err.value.tick == 0
    assert "MuJoCo found" in err.value.state


@pytest.mark.parametrize("many", [False, True])
def test_orbit_fidelity_nan_state_raises(many):
    plant = _plant("orbit")
    plant.step_many(10) if many else [plant.step() for _ in range(10)]
    plant.x[4] = np.nan   # v_y
    with pytest.raises(PlantDiverged) as err:
        plant.step_many(5) if many else plant.step()
    assert err.value.tick == (14 if many else 10)   # step_many: the last tick of the batch
    assert "r_eci_m" in err.value.state and "v_eci_mps" in err.value.state


def test_environment_refresh_that_never_settles_is_bounded():
    """A cache that can never be satisfied (here: the day refresh made a no-op) ends in
    PlantDiverged after plant.plant._MAX_REFRESH_PASSES passes instead of looping."""
    plant = _plant()
    plant.step()
    plant._refresh_day = lambda: None
    plant.P[forces.DAY_T0_US] = plant.P[forces.DAY_T1_US] = 0.0   # today is not cached
    with pytest.raises(PlantDiverged) as err:
        plant.step()
    assert "did not settle" in err.value.state


@pytest.fixture
def diverging_plant(monkeypatch):
    """The run's plant gets NaN in its body rate once it reaches NAN_AT_TICK."""
    def build(scn, spec):
        plant = build_plant(scn, spec)
        step = plant.step

        def corrupting_step():
            if plant.tick == NAN_AT_TICK:
                plant._qvel[3] = np.nan
            step()
        plant.step = corrupting_step
        return plant
    monkeypatch.setattr(runner, "build_plant", build)


@pytest.mark.bus
@pytest.mark.timeout(300)
@pytest.mark.parametrize("mode", ["direct", "inprocess", "hil"])
def test_diverged_plant_ends_run_as_plant_diverged(tmp_path, diverging_plant, mode):
    out = tmp_path / mode
    run = run_bench(QUICKSTART, out, **{"run.mode": mode, "run.duration_s": 60.0, "output.plots": False,
                                        "output.truth_rate_hz": 10.0, "output.fsw_rate_hz": 10.0})
    s = run.summary
    assert s["end_reason"] == "plant_diverged", s["end_detail"]
    assert s["diverged"]["tick"] == NAN_AT_TICK
    assert f"tick {NAN_AT_TICK} " in s["end_detail"] and "w_body_radps" in s["end_detail"]
    assert json.loads((out / "summary.json").read_text())["end_reason"] == "plant_diverged"
    # every truth row up to the diverged tick, none after it
    assert run.truth["tick"].iloc[-1] == NAN_AT_TICK
    assert np.isfinite(run.truth["w_body_radps_x"]).all()
    assert len(pd.read_parquet(out / "fsw.parquet")) >= NAN_AT_TICK
    assert not (out / "truth.arrows").exists() and not (out / "fsw.arrows").exists()
