"""MuJoCo's passive-force callback, compiled: the environment's forces at every RK4 stage.

MuJoCo's `xfrc_applied` would hold a force constant across the four stages of an RK4
step, which degrades the orbit integration to first order in the force's state
dependence. Instead the plant installs `mjcb_passive`, which MuJoCo calls at every
stage with the stage's state and time. A Python callback costs about 60 µs a step;
this one is a numba `cfunc` (a native function pointer): about 0.5 µs a stage with
the full environment (12 plates with Sentman drag and lift, SRP, zonal gravity, GG
and magnetic torques), against MuJoCo's own ~1.9 µs a stage (benchmarks/bench_plant.py).
The callback also applies the wheel motors' torques (MuJoCo's actuation stage is off
in the plant's model: see plant.plant).

The callback receives only `(const mjModel*, mjData*)`. It finds the stage's `time`,
`qpos`, `qvel`, `qfrc_passive` and `userdata` through their byte offsets inside
`mjData`, which `_discover_offsets()` measures once per process on a probe model by
looking for known values (a sentinel time, the known array addresses) in the struct's
memory. The parameters of the force model (tick-held environment values, plates,
mass properties, actuator wrenches) live in `mjData.userdata` as one flat float64
block (layout in `plant.forces`), so several plants can coexist in one process even
though MuJoCo callbacks are process-wide. The same offsets let `tick_kernel()` run a
whole 6dof tick (pre-step kernel, MuJoCo's C `mj_step`, post-step environment
refresh) as one compiled call.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import mujoco
import numba
import numpy as np
from numba import carray, types
from numba.core import cgutils
from numba.extending import intrinsic

from plant import forces

_PROBE_XML = """<mujoco><option timestep="0.1" integrator="RK4"/><size nuserdata="7"/>
<worldbody><body><freejoint/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
<body><joint name="j" type="hinge" axis="1 0 0"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
</body></worldbody><actuator><general joint="j" dyntype="integrator" gainprm="1" biastype="none"/></actuator>
<sensor><jointpos joint="j"/></sensor></mujoco>"""


@functools.lru_cache(maxsize=1)
def _discover_offsets() -> tuple[int, int, int, int, int, int]:
    """Byte offsets of (time, qpos, qvel, qfrc_passive, userdata, ctrl) inside mjData."""
    m = mujoco.MjModel.from_xml_string(_PROBE_XML)
    d = mujoco.MjData(m)
    sentinel = 8.125e8 + 0.5
    d.time = sentinel
    # mjData's fixed header (solver statistics) is ~160 kB and `time` follows it: scan
    # forward in chunks and stop at the first match, so that the scan never reads far
    # past the struct (into memory that may not be mapped)
    chunk, nwords, t_word = 4096, 0, -1
    while t_word < 0 and nwords < 240_000:
        nwords += chunk
        words_f = np.frombuffer((ctypes.c_double * nwords).from_address(d._address), dtype=np.float64)
        hits = np.nonzero(words_f[nwords - chunk:] == sentinel)[0] + (nwords - chunk)
        # a copy of the value elsewhere is not the field: the field follows a second value
        d.time = sentinel + 1.0
        hits = hits[words_f[hits] == sentinel + 1.0]
        d.time = sentinel
        if len(hits) > 1:
            raise RuntimeError(f"cannot locate mjData.time in MuJoCo {mujoco.__version__} (found {len(hits)})")
        if len(hits) == 1:
            t_word = int(hits[0])
    if t_word < 0:
        raise RuntimeError(f"cannot locate mjData.time in MuJoCo {mujoco.__version__}")
    nwords = t_word + 400     # the array pointers follow `time` closely (mjdata.h)
    words_i = np.frombuffer((ctypes.c_int64 * nwords).from_address(d._address), dtype=np.int64)

    def field(arr, last=False):
        loc = np.nonzero(words_i[t_word:t_word + 400] == arr.ctypes.data)[0]
        if len(loc) == 0:
            raise RuntimeError("cannot locate an mjData array pointer")
        return 8 * (t_word + int(loc[-1] if last else loc[0]))

    qvel = field(d.qvel)
    qpos = qvel - 8  # qpos immediately precedes qvel in mjData (mjdata.h)
    if words_i[qpos // 8] != d.qpos.ctypes.data:
        raise RuntimeError("mjData layout differs from the expected qpos/qvel order")
    return 8 * t_word, qpos, qvel, field(d.qfrc_passive), field(d.userdata, last=True), field(d.ctrl)


@intrinsic
def _addr(typingctx, base, offset):
    """Pointer `base + offset` (bytes)."""
    sig = types.voidptr(types.voidptr, types.int64)

    def codegen(cgctx, builder, sig, args):
        p = builder.ptrtoint(args[0], cgutils.intp_t)
        return builder.inttoptr(builder.add(p, args[1]), cgutils.voidptr_t)
    return sig, codegen


@intrinsic
def _ptr_int(typingctx, ptr):
    sig = types.int64(types.voidptr)

    def codegen(cgctx, builder, sig, args):
        return builder.ptrtoint(args[0], cgutils.intp_t)
    return sig, codegen


@intrinsic
def _deref_ptr(typingctx, ptr):
    """Read a pointer stored at `ptr` (a `double**` read as `void*`)."""
    sig = types.voidptr(types.voidptr)

    def codegen(cgctx, builder, sig, args):
        pp = builder.bitcast(args[0], cgutils.voidptr_t.as_pointer())
        return builder.load(pp)
    return sig, codegen


@intrinsic
def _int_ptr(typingctx, address):
    """The pointer held in an integer (an address from MjModel/MjData._address)."""
    sig = types.voidptr(types.int64)

    def codegen(cgctx, builder, sig, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return sig, codegen


def _mujoco_library_path() -> str:
    """MuJoCo's shared library inside the `mujoco` package (the one its bindings load)."""
    pkg = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
        found = sorted(pkg.glob(pattern))
        if found:
            return str(found[0])
    raise RuntimeError(f"cannot find MuJoCo's shared library in {pkg}")


@functools.lru_cache(maxsize=1)
def _mj_step_c():
    """MuJoCo's C `mj_step(const mjModel*, mjData*)` as a ctypes function numba can call.

    The same library (dlopen returns the loaded one), so the passive callback installed
    through the bindings is the one it calls."""
    fn = ctypes.CDLL(_mujoco_library_path()).mj_step
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = None
    return fn


@functools.lru_cache(maxsize=1)
def tick_kernel():
    """One 6dof tick compiled into a single call: `forces.pre_6dof`, `SUBSTEPS` calls of
    MuJoCo's C `mj_step`, then `forces.post_6dof_env` (or only `forces.post_6dof`).

    `tick(wmm, wheel_mode, wheel_value, dipole_cmd, model_address, data_address,
    with_env) -> NEED_* flags` (0 without env). Like the callback, it reaches the
    parameter block (`userdata`), `qpos`, `qvel` and `ctrl` through their offsets in
    mjData. Calling `mj_step` from compiled code skips the bindings' per-call cost
    (~1 µs of a ~20 µs tick) and the Python round trips between the three steps; the
    arithmetic is that of `mujoco.mj_step`. MuJoCo's fatal errors (which the bindings
    turn into exceptions) cannot occur for the plant's fixed model short of running out
    of memory; warnings land in `MjData.warning` as usual."""
    off_time, off_qpos, off_qvel, _, off_user, off_ctrl = _discover_offsets()
    mj_step = _mj_step_c()
    pre, post, post_env = forces.pre_6dof, forces.post_6dof, forces.post_6dof_env

    @numba.njit
    def tick(wmm, wheel_mode, wheel_value, dipole_cmd, model_address, data_address, with_env):
        mp = _int_ptr(model_address)
        dp = _int_ptr(data_address)
        user_p = _deref_ptr(_addr(dp, off_user))
        P = carray(user_p, int(carray(user_p, forces.PARAM_HEADER, dtype=np.float64)[forces.N_USERDATA]),
                   dtype=np.float64)
        nw = int(P[forces.N_WHEELS])
        qpos = carray(_deref_ptr(_addr(dp, off_qpos)), 7 + nw, dtype=np.float64)
        qvel = carray(_deref_ptr(_addr(dp, off_qvel)), 6 + nw, dtype=np.float64)
        ctrl = carray(_deref_ptr(_addr(dp, off_ctrl)), nw, dtype=np.float64)
        # MjData.time = the tick start: the stage times the callback reads follow from it
        carray(_addr(dp, off_time), 1, dtype=np.float64)[0] = pre(P, qpos, qvel, ctrl, wheel_mode,
                                                                   wheel_value, dipole_cmd)
        for _ in range(int(P[forces.SUBSTEPS])):
            mj_step(mp, dp)
        if with_env:
            return post_env(P, wmm, qpos, qvel)
        post(P, qpos, qvel)
        return 0

    return tick


@functools.lru_cache(maxsize=1)
def passive_callback():
    """The compiled callback as a ctypes function pointer for `mujoco.set_mjcb_passive`."""
    off_time, off_qpos, off_qvel, off_qfrc, off_user, _ = _discover_offsets()
    wrench_stage = forces.wrench_6dof_stage

    @numba.cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
    def cb(mp, dp):
        t = carray(_addr(dp, off_time), 1, dtype=np.float64)[0]
        qpos_p = _deref_ptr(_addr(dp, off_qpos))
        qvel_p = _deref_ptr(_addr(dp, off_qvel))
        qfrc_p = _deref_ptr(_addr(dp, off_qfrc))
        user_p = _deref_ptr(_addr(dp, off_user))
        if _ptr_int(user_p) == 0:
            return  # a model without userdata: not a plant's
        params = carray(user_p, forces.PARAM_HEADER, dtype=np.float64)
        if params[forces.MAGIC] != forces.MAGIC_VALUE:
            return  # some other MjData (a copy, a user's model): no forces of ours
        n_user = int(params[forces.N_USERDATA])
        n_wheels = int(params[forces.N_WHEELS])
        user = carray(user_p, n_user, dtype=np.float64)
        qpos = carray(qpos_p, 7 + n_wheels, dtype=np.float64)
        qvel = carray(qvel_p, 6 + n_wheels, dtype=np.float64)
        qfrc = carray(qfrc_p, 6 + n_wheels, dtype=np.float64)
        wrench_stage(user, t, qpos, qvel, qfrc)

    return cb, ctypes.cast(cb.address, ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p))


def install() -> None:
    """Install the callback (process-wide; idempotent)."""
    cb, fp = passive_callback()
    mujoco.set_mjcb_passive(fp)
