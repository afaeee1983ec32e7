"""Speed of the truth plant: one tick of each fidelity, the environment evaluator, and
a side-by-side Basilisk run of a comparable scenario when Basilisk is installed.

Figures (best of a few repeats, after numba warm-up; time.perf_counter):
``plant_6dof_step_us`` / ``plant_6dof_rtf``: one `Plant.step()` plus `Plant.truth()` in
the 6dof fidelity with the full environment (NRLMSIS 2.1 on its 10 s cadence, WMM2025
every tick, Sun and conical shadow, the 3U's 8 plates with Sentman drag/lift and SRP,
gravity-gradient and magnetic torques, zonal J2..J6, three wheels commanded), at a
0.1 s tick; rtf = simulated seconds per wall second. ``plant_6dof_attitude_loop_step_us``:
the same plus the bench's own attitude loop in-process at 10 Hz (every tick): the
flight software's quaternion-feedback wheel law (`firmware_sim.attitude.control.
wheel_control`, inertial hold) fed from the truth's attitude, rate and wheel momenta,
its wheel torques commanded back (`Plant.command_wheels`), no bus, no estimator: the
same work as Basilisk's in-process loop. ``plant_orbit_*``: the orbit
fidelity through `Plant.step_many` (the compiled multi-tick loop), per tick, with
the same environment; ``plant_orbit_step_loop_us`` is one `step()` + `truth()` from
Python. ``env_eval_us``: one full environment + plate-force evaluation of one state
(`Plant.evaluate_states` with one state); ``env_batch_eval_us``: per state in a batch
of 1000. ``plant_6dof_matched_*``: the 6dof plant with the Basilisk scenario's environment
(J2, exponential atmosphere, gravity gradient; no SRP, shadow or magnetic torque; the
field, Sun and shadow are still computed for the truth).

Side by side, when the ``bsk`` package (the ``peers`` extra) imports (else
``basilisk_note`` says why): ``basilisk_6dof_step_us`` / ``basilisk_6dof_rtf``, one
0.1 s tick of Basilisk's comparable scenario (3U hub, three balanced wheels, point mass
+ J2, exponential atmosphere with six-facet drag, gravity gradient, RK4, and its MRP
attitude loop in-process at 10 Hz: simpleNav -> inertial3D -> attTrackingError ->
mrpFeedback -> rwMotorTorque); then ratios Basilisk time / our time (> 1: this plant
is faster): ``plant_6dof_vs_basilisk`` (our full environment, plant only: step +
truth, no flight loop, which in the bench runs in its own process),
``plant_6dof_matched_vs_basilisk``
(the matched environment, plant only), and ``plant_6dof_attitude_loop_vs_basilisk`` /
``plant_6dof_matched_attitude_loop_vs_basilisk`` (plant + the attitude loop above: both
sides do the same kind of work). All ratios come from alternating 100 s stretches of
Basilisk and of each of our loops in the same run (best of nine each), so every side
sees the same machine load; ``plant_6dof_side_by_side_step_us`` and
``plant_6dof_attitude_loop_side_by_side_step_us`` are our per-tick times in them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
R0 = np.array([5356.261e3, 1948.983e3, 3310.326e3])       # seed 000 Phase II start (extract-000 §7)
V0 = np.array([-4.476052e3, 4.317133e3, 4.680555e3])
TICK_S = 0.1


def _matched_env():
    """The environment of the Basilisk scenario: J2, exponential atmosphere, gravity
    gradient; no SRP, shadow or magnetic torque."""
    from plant.plant import EnvironmentConfig
    return EnvironmentConfig(gravity="zonal", zonal_degree=2, atmosphere="exponential", srp=False,
                             eclipse="none", magnetic_torque=False)


def _plant(fidelity: str, env=None):
    from plant.environment.time import Epoch
    from plant.plant import EnvironmentConfig, Plant
    from plant.spacecraft import load_spacecraft
    spec = load_spacecraft(ROOT / "spacecraft" / "3u.toml")
    p = Plant(spec, env or EnvironmentConfig(), Epoch.from_iso("2025-03-20T12:00:00Z"), R0, V0,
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


def _best_per_call_us(fn, n: int, repeats: int = 5) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def _plant_figures() -> dict:
    out = {}
    p6 = _plant("6dof")

    def loop6(n):
        for _ in range(n):
            p6.step()
            p6.truth()
    loop6(200)
    us = _best_per_call_us(loop6, 2000)
    out["plant_6dof_step_us"] = us
    out["plant_6dof_rtf"] = TICK_S / (us * 1e-6)

    pm = _plant("6dof", _matched_env())

    def loopm(n):
        for _ in range(n):
            pm.step()
            pm.truth()
    loopm(200)
    out["plant_6dof_matched_step_us"] = _best_per_call_us(loopm, 2000)
    out["plant_6dof_matched_rtf"] = TICK_S / (out["plant_6dof_matched_step_us"] * 1e-6)

    loop_tick = _attitude_loop(_plant("6dof"))

    def loopa(n):
        for _ in range(n):
            loop_tick()
    loopa(200)
    out["plant_6dof_attitude_loop_step_us"] = _best_per_call_us(loopa, 2000)

    po = _plant("orbit")
    po.step_many(200)

    def many(n):
        po.step_many(n)
        po.truth()
    us = _best_per_call_us(many, 20000)
    out["plant_orbit_step_us"] = us
    out["plant_orbit_rtf"] = TICK_S / (us * 1e-6)

    def loopo(n):
        for _ in range(n):
            po.step()
            po.truth()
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
    spec = load_spacecraft(ROOT / "spacecraft" / "3u.toml")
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


def _side_by_side(rounds: int = 9, sim_s: float = 100.0) -> dict:
    """Basilisk and our 6dof plant (full and matched environment, each without and with
    the attitude loop) in alternating stretches of sim_s simulated seconds, best of
    each: the machine's load is shared."""
    advance = _basilisk_setup()
    n = int(round(sim_s / TICK_S))

    def plant_only(p):
        def tick() -> None:
            p.step()
            p.truth()
        return tick
    loops = {"f": plant_only(_plant("6dof")), "m": plant_only(_plant("6dof", _matched_env())),
             "fa": _attitude_loop(_plant("6dof")), "ma": _attitude_loop(_plant("6dof", _matched_env()))}

    def wall(tick) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            tick()
        return time.perf_counter() - t0
    for tick in loops.values():
        wall(tick)
    best = {k: np.inf for k in ("b", *loops)}
    for _ in range(rounds):
        best["b"] = min(best["b"], advance(sim_s))
        for k, tick in loops.items():
            best[k] = min(best[k], wall(tick))
    return {"basilisk_6dof_rtf": sim_s / best["b"], "basilisk_6dof_step_us": best["b"] / n * 1e6,
            "plant_6dof_side_by_side_step_us": best["f"] / n * 1e6,
            "plant_6dof_attitude_loop_side_by_side_step_us": best["fa"] / n * 1e6,
            "plant_6dof_vs_basilisk": best["b"] / best["f"],
            "plant_6dof_matched_vs_basilisk": best["b"] / best["m"],
            "plant_6dof_attitude_loop_vs_basilisk": best["b"] / best["fa"],
            "plant_6dof_matched_attitude_loop_vs_basilisk": best["b"] / best["ma"]}


def run() -> dict:
    out = _plant_figures()
    try:
        out.update(_side_by_side())
    except ImportError as err:
        out["basilisk_note"] = f"Basilisk not importable ({err}); install the 'peers' extra to compare"
    except Exception as err:  # noqa: BLE001 - the plant's figures stand without the peer
        out["basilisk_note"] = f"Basilisk run failed: {type(err).__name__}: {err}"
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=2))
