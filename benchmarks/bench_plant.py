"""Speed of the truth plant, side by side with Basilisk in one run: one tick of each
fidelity with the full environment, the same with Basilisk's environment, and a
Basilisk run of a comparable scenario when Basilisk is installed.

The plant measured is the plant alone (no sensors, bus or flight software), at a 0.1 s
tick, with the full environment: NRLMSIS 2.1 on its 10 s density cadence, WMM2025
every tick, the Almanac Sun with conical shadow and SRP, zonal J2..J6 about the CIP,
gravity-gradient and magnetic torques, and a 3U with three wheels and 12 plates
(`spacecraft_12_plates`: the 3u.toml bus with its six faces and two rear panels plus
four more two-sided panels; Sentman drag and lift on every face). Figures:

``plant_6dof_step_us`` / ``plant_6dof_rtf``: one `Plant.step()` plus `Plant.truth()`
in the 6dof fidelity (MuJoCo RK4, the force model at every stage); rtf = simulated
seconds per wall second. ``plant_orbit_step_us`` / ``plant_orbit_rtf``: the orbit
fidelity, `Plant.step_many(20000)` then one `truth()`, per tick (its own RK4, the
same force model at every stage). ``plant_6dof_matched_*``: the 6dof plant with the
Basilisk scenario's environment (J2, exponential atmosphere, gravity gradient; no
SRP, shadow or magnetic torque; the field, Sun and shadow still computed for the
truth). ``plant_6dof_attitude_loop_step_us``: the 6dof plant plus the bench's own
attitude loop in-process at 10 Hz (`_attitude_loop`: the same kind of work as
Basilisk's in-process loop). ``plant_orbit_step_loop_us``: one orbit `step()` +
`truth()` from Python. ``plant_orbit_seed000_step_us``: `step_many(20000)` + `truth()`
on seed 000 Phase II (scenarios/seed000_phase2.toml: one hyperthermal specular plate,
the 1-D table atmosphere, no lift, SRP or magnetic torque), a much lighter force
model than the full environment above. ``env_eval_us`` / ``env_batch_eval_us``: one
full environment + plate-force evaluation of one state (`Plant.evaluate_states`), and
per state in a batch of 1000.

Basilisk (the ``bsk`` package; else ``basilisk_note`` says why):
``basilisk_6dof_step_us`` / ``basilisk_6dof_rtf``, one 0.1 s tick of its comparable
scenario (3U hub, three balanced wheels, point mass + J2, exponential atmosphere with
six-facet drag, gravity gradient, RK4, its MRP attitude loop in-process at 10 Hz:
simpleNav -> inertial3D -> attTrackingError -> mrpFeedback -> rwMotorTorque); then
Basilisk time / our time (> 1: this plant is faster): ``plant_6dof_vs_basilisk`` (our
full environment, plant only), ``plant_6dof_matched_vs_basilisk`` (Basilisk's
environment, plant only), ``plant_6dof_attitude_loop_vs_basilisk`` /
``plant_6dof_matched_attitude_loop_vs_basilisk`` (plant + attitude loop: both sides
do the same kind of work).

Method: every loop above runs in alternating stretches in the same process (Basilisk
100 s, each 6dof loop 100 s, the orbit plant 2000 s of simulated time), ``ROUNDS``
rounds after a warm-up, so that every side sees the same machine load; a ``*_step_us``
is the median over the rounds of the stretch's time per tick, a ratio the median over
the rounds of the two stretches' ratio (time.perf_counter).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])       # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
TICK_S = 0.1
ROUNDS = 9
SIM_6DOF_S = 100.0
SIM_ORBIT_S = 2000.0


def spacecraft_12_plates():
    """The benchmark's vehicle: spacecraft/3u.toml (six bus faces, two rear panels,
    three wheels) with four more two-sided 0.03 m^2 panels (two at the rear along +-y,
    two mid-body along +-x): 12 plates, 18 faces."""
    from plant.spacecraft import PlateSpec, load_spacecraft
    spec = load_spacecraft(ROOT / "spacecraft" / "3u.toml")
    extra = [PlateSpec(name=f"panel_{k}", area_m2=0.03, normal=n, cp_m=c, two_sided=True, mass_kg=0.05)
             for k, (n, c) in enumerate((([1.0, 0.0, 0.0], [0.0, 0.1, -0.12]), ([1.0, 0.0, 0.0], [0.0, -0.1, -0.12]),
                                         ([0.0, 1.0, 0.0], [0.1, 0.0, 0.05]), ([0.0, 1.0, 0.0], [-0.1, 0.0, 0.05])))]
    return spec.model_copy(update={"plates": list(spec.plates) + extra})


def _matched_env():
    """The environment of the Basilisk scenario: J2, exponential atmosphere, gravity
    gradient; no SRP, shadow or magnetic torque."""
    from plant.plant import EnvironmentConfig
    return EnvironmentConfig(gravity="zonal", zonal_degree=2, atmosphere="exponential", srp=False,
                             eclipse="none", magnetic_torque=False)


def _plant(fidelity: str, env=None):
    from plant.environment.time import Epoch
    from plant.plant import EnvironmentConfig, Plant
    p = Plant(spacecraft_12_plates(), env or EnvironmentConfig(), Epoch.from_iso("2025-03-20T12:00:00Z"), R0, V0,
              q_ib=[0.9, 0.1, -0.3, 0.2], w_body_radps=[0.001, -0.002, 0.0005], fidelity=fidelity)
    p.command_wheels(np.zeros(3, dtype=np.int8), np.array([1e-5, -2e-5, 5e-6]))
    p.command_dipole([0.05, -0.02, 0.01])
    return p


def _attitude_loop(p):
    """The bench's attitude loop, in-process from truth: one call per tick (10 Hz).

    Quaternion-feedback wheel law of the flight software (inertial hold of the
    identity attitude, as Basilisk's inertial3D with sigma_R0N = 0), wheel momenta
    from the truth's wheel speeds, torques back to the plant in torque mode."""
    from firmware_sim.attitude.control import AttitudeControlSpec, target_inertial, wheel_control
    sc = p.spec
    _, _, inertia = sc.mass_properties()
    axes = np.array([w.axis for w in sc.wheels], float).T
    spec = AttitudeControlSpec(inertia_kgm2=inertia, kp_Nm=4e-4, kd_Nms=4e-3,
                               tau_max_Nm=min(w.max_torque_Nm for w in sc.wheels),
                               h_max_Nms=min(w.rotor_inertia_kgm2 * w.max_speed_radps for w in sc.wheels),
                               wheel_axes_body=axes)
    rotor = np.array([w.rotor_inertia_kgm2 for w in sc.wheels])
    target = target_inertial([1.0, 0.0, 0.0, 0.0])
    torque_mode = np.zeros(len(sc.wheels), dtype=np.int8)

    def tick() -> None:
        p.step()
        t = p.truth()
        cmd = wheel_control(spec, t.q_ib, t.w_body_radps, rotor * t.wheel_speed_radps, target)
        p.command_wheels(torque_mode, cmd.wheel_torque_Nm)
    return tick


def _ticks(tick, n: int):
    """A stretch of n ticks of one per-tick callable: wall seconds."""
    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            tick()
        return time.perf_counter() - t0
    return run


def _stepped(p, n: int):
    """A stretch of n ticks of `Plant.step()` + `Plant.truth()`."""
    def tick() -> None:
        p.step()
        p.truth()
    return _ticks(tick, n)


def _many(p, n: int):
    """A stretch of `Plant.step_many(n)` + one `Plant.truth()`: wall seconds."""
    def run() -> float:
        t0 = time.perf_counter()
        p.step_many(n)
        p.truth()
        return time.perf_counter() - t0
    return run


def _seed000_orbit_plant():
    from bench.run.build import build_plant
    from bench.scenario import load_scenario
    return build_plant(load_scenario(ROOT / "scenarios" / "seed000_phase2.toml"))


def _best_per_call_us(fn, n: int, repeats: int = 5) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def _basilisk_setup():
    """The comparable Basilisk scenario, built and warmed up; returns advance(sim_s) -> wall s.

    The scenario: 3U rigid hub (our spec's mass and
    inertia), three balanced reaction wheels, point mass + J2 (a degree-2 field set in
    code: Basilisk's own coefficient files are not shipped in its wheel), Basilisk's
    exponential atmosphere with six-facet drag, gravity gradient, its RK4 at 0.1 s, and
    its attitude loop in-process at 10 Hz (simpleNav -> inertial3D -> attTrackingError
    -> mrpFeedback -> rwMotorTorque -> the wheels)."""
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import attTrackingError, inertial3D, mrpFeedback, rwMotorTorque
    from Basilisk.simulation import (GravityGradientEffector, exponentialAtmosphere,
                                     facetDragDynamicEffector, gravityEffector,
                                     reactionWheelStateEffector, simpleNav, spacecraft)
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody, simIncludeRW

    from plant.constants import GM_EARTH_M3PS2, J_ZONAL_EGM96, R_EQ_EGM96_M
    from plant.spacecraft import load_spacecraft
    spec = load_spacecraft(ROOT / "spacecraft" / "3u.toml")   # its six facets: the bus box
    m, _, inertia = spec.mass_properties()

    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("dyn")
    dt_ns = macros.sec2nano(TICK_S)
    proc.addTask(sim.CreateNewTask("dynTask", dt_ns))
    proc.addTask(sim.CreateNewTask("fswTask", dt_ns))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "cubesat3u"
    sc.hub.mHub = float(m)
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = inertia.tolist()
    sc.hub.r_CN_NInit = [[x] for x in R0]
    sc.hub.v_CN_NInit = [[x] for x in V0]
    sc.hub.sigma_BNInit = [[0.1], [0.2], [-0.3]]
    sc.hub.omega_BN_BInit = [[0.001], [-0.002], [0.0005]]
    sim.AddModelToTask("dynTask", sc)

    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    sh = gravityEffector.SphericalHarmonicsGravityModel()
    sh.muBody = GM_EARTH_M3PS2
    sh.radEquator = R_EQ_EGM96_M
    sh.cBar = [[1.0], [0.0, 0.0], [-J_ZONAL_EGM96[2] / np.sqrt(5.0), 0.0, 0.0]]   # C20 = -J2/sqrt(5)
    sh.sBar = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]
    sh.maxDeg = 2
    earth.gravityModel = sh
    earth.mu = GM_EARTH_M3PS2
    earth.radEquator = R_EQ_EGM96_M
    grav.addBodiesTo(sc)

    rw_factory = simIncludeRW.rwFactory()
    for w in spec.wheels:
        rw_factory.create("custom", list(w.axis), Omega=0.0, Omega_max=w.max_speed_radps * 30.0 / np.pi,
                          maxMomentum=w.rotor_inertia_kgm2 * w.max_speed_radps, u_max=w.max_torque_Nm,
                          RWModel=messaging.BalancedWheels)
    rw_eff = reactionWheelStateEffector.ReactionWheelStateEffector()
    rw_eff.ModelTag = "rw"
    rw_factory.addToSpacecraft(sc.ModelTag, rw_eff, sc)
    sim.AddModelToTask("dynTask", rw_eff, 2)

    atmo = exponentialAtmosphere.ExponentialAtmosphere()
    atmo.ModelTag = "atmo"
    atmo.planetRadius = R_EQ_EGM96_M
    atmo.baseDensity = 1.217
    atmo.scaleHeight = 8500.0
    atmo.addSpacecraftToModel(sc.scStateOutMsg)
    sim.AddModelToTask("dynTask", atmo)
    drag = facetDragDynamicEffector.FacetDragDynamicEffector()
    drag.ModelTag = "drag"
    hx, hy, hz = (0.5 * s for s in spec.bus.size_m)
    for n_b, loc, area in (([1, 0, 0], [hx, 0, 0], 2 * hy * 2 * hz), ([-1, 0, 0], [-hx, 0, 0], 2 * hy * 2 * hz),
                           ([0, 1, 0], [0, hy, 0], 2 * hx * 2 * hz), ([0, -1, 0], [0, -hy, 0], 2 * hx * 2 * hz),
                           ([0, 0, 1], [0, 0, hz], 4 * hx * hy), ([0, 0, -1], [0, 0, -hz], 4 * hx * hy)):
        drag.addFacet(area, 2.2, n_b, loc)
    drag.atmoDensInMsg.subscribeTo(atmo.envOutMsgs[0])
    sc.addDynamicEffector(drag)
    sim.AddModelToTask("dynTask", drag)
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gravityGradient"
    gg.addPlanetName(earth.planetName)
    sc.addDynamicEffector(gg)
    sim.AddModelToTask("dynTask", gg)
    nav = simpleNav.SimpleNav()
    nav.ModelTag = "nav"
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    sim.AddModelToTask("dynTask", nav)

    ref = inertial3D.inertial3D()
    ref.ModelTag = "ref"
    ref.sigma_R0N = [0.0, 0.0, 0.0]
    sim.AddModelToTask("fswTask", ref)
    err = attTrackingError.attTrackingError()
    err.ModelTag = "err"
    err.attNavInMsg.subscribeTo(nav.attOutMsg)
    err.attRefInMsg.subscribeTo(ref.attRefOutMsg)
    sim.AddModelToTask("fswTask", err)
    veh = messaging.VehicleConfigMsgPayload()
    veh.ISCPntB_B = inertia.ravel().tolist()
    veh_msg = messaging.VehicleConfigMsg().write(veh)
    rw_cfg_msg = rw_factory.getConfigMessage()
    ctrl = mrpFeedback.mrpFeedback()
    ctrl.ModelTag = "mrpFeedback"
    ctrl.K = 2e-4
    ctrl.P = 4e-3
    ctrl.Ki = -1.0
    ctrl.guidInMsg.subscribeTo(err.attGuidOutMsg)
    ctrl.vehConfigInMsg.subscribeTo(veh_msg)
    ctrl.rwParamsInMsg.subscribeTo(rw_cfg_msg)
    ctrl.rwSpeedsInMsg.subscribeTo(rw_eff.rwSpeedOutMsg)
    sim.AddModelToTask("fswTask", ctrl)
    alloc = rwMotorTorque.rwMotorTorque()
    alloc.ModelTag = "rwMotorTorque"
    alloc.controlAxes_B = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    alloc.vehControlInMsg.subscribeTo(ctrl.cmdTorqueOutMsg)
    alloc.rwParamsInMsg.subscribeTo(rw_cfg_msg)
    rw_eff.rwMotorCmdInMsg.subscribeTo(alloc.rwMotorTorqueOutMsg)
    sim.AddModelToTask("fswTask", alloc)

    sim.InitializeSimulation()
    clock = {"t_s": 10.0}
    sim.ConfigureStopTime(macros.sec2nano(clock["t_s"]))
    sim.ExecuteSimulation()                         # warm-up

    def advance(sim_s: float) -> float:
        clock["t_s"] += sim_s
        t0 = time.perf_counter()
        sim.ConfigureStopTime(macros.sec2nano(clock["t_s"]))
        sim.ExecuteSimulation()
        wall = time.perf_counter() - t0
        if not np.all(np.isfinite(np.array(sc.scStateOutMsg.read().r_BN_N))):
            raise RuntimeError("the Basilisk comparison run diverged")
        return wall
    return advance


def _side_by_side() -> dict:
    """Every loop in alternating stretches, ROUNDS rounds; medians (module docstring)."""
    n6 = int(round(SIM_6DOF_S / TICK_S))
    no = int(round(SIM_ORBIT_S / TICK_S))
    stretches = {
        "plant_6dof": (_stepped(_plant("6dof"), n6), n6),
        "plant_6dof_matched": (_stepped(_plant("6dof", _matched_env()), n6), n6),
        "plant_6dof_attitude_loop": (_ticks(_attitude_loop(_plant("6dof")), n6), n6),
        "plant_6dof_matched_attitude_loop": (_ticks(_attitude_loop(_plant("6dof", _matched_env())), n6), n6),
        "plant_orbit": (_many(_plant("orbit"), no), no),
    }
    out: dict = {}
    try:
        stretches["plant_orbit_seed000"] = (_many(_seed000_orbit_plant(), no), no)
    except Exception as err:  # noqa: BLE001 - a scenario problem must not hide the plant's figures
        out["plant_orbit_seed000_note"] = f"seed 000 Phase II plant not built: {type(err).__name__}: {err}"
    try:
        advance = _basilisk_setup()
        stretches["basilisk_6dof"] = (lambda: advance(SIM_6DOF_S), n6)
    except ImportError as err:
        out["basilisk_note"] = f"Basilisk not importable ({err}); run `make peers` to compare"
    except Exception as err:  # noqa: BLE001 - the plant's figures stand without the peer
        out["basilisk_note"] = f"Basilisk run failed: {type(err).__name__}: {err}"
    for run, _ in stretches.values():          # warm-up: numba caches, MuJoCo, first MSIS calls
        run()
    walls = {k: [] for k in stretches}
    for _ in range(ROUNDS):
        for k, (run, _) in stretches.items():
            walls[k].append(run())
    for k, (_, n) in stretches.items():
        us = float(np.median(walls[k])) / n * 1e6
        out[f"{k}_step_us"] = us
        out[f"{k}_rtf"] = TICK_S / (us * 1e-6)
    if "basilisk_6dof" in walls:
        b = np.array(walls["basilisk_6dof"])
        for k in ("plant_6dof", "plant_6dof_matched", "plant_6dof_attitude_loop",
                  "plant_6dof_matched_attitude_loop"):
            out[f"{k}_vs_basilisk"] = float(np.median(b / np.array(walls[k])))
    return out


def _single_figures(p6) -> dict:
    """Figures that are not a plant-to-peer comparison: a Python-stepped orbit tick and
    the environment evaluator (best of five)."""
    out = {}
    po = _plant("orbit")
    po.step_many(200)

    def loopo(n):
        for _ in range(n):
            po.step()
            po.truth()
    loopo(200)
    out["plant_orbit_step_loop_us"] = _best_per_call_us(loopo, 2000)
    rng = np.random.default_rng(7)
    n = 1000
    r = R0 + rng.normal(0.0, 1e4, (n, 3))
    v = V0 + rng.normal(0.0, 10.0, (n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    p6.evaluate_states(r[:1], v[:1], q[:1])
    out["env_eval_us"] = _best_per_call_us(lambda k: [p6.evaluate_states(r[:1], v[:1], q[:1]) for _ in range(k)], 2000)
    out["env_batch_eval_us"] = _best_per_call_us(lambda k: [p6.evaluate_states(r, v, q) for _ in range(k)], 20) / n
    return out


def run() -> dict:
    out = _side_by_side()
    p6 = _plant("6dof")
    for _ in range(10):
        p6.step()
    out.update(_single_figures(p6))
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2))
