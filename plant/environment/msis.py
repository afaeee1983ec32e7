"""NRLMSIS 2.x called from compiled code: the plant's density refresh without pymsis's
Python input handling.

pymsis.calculate spends ~40 us a call in input handling around a model call of a few
us. `msis_pair_kernel` lays the inputs out itself (equal to pymsis.calculate's bit for
bit) and calls the loaded extension's own Fortran routine by address, at two
altitudes; `MsisPointEvaluator` finds that address and keeps the model's global
switches those of the spec. The plant's compiled tick calls the kernel with the
address held in its parameter block. The models themselves, and pymsis's batched
path, are `plant.environment.atmosphere`.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_AMU_KG = 1.66053906660e-27          # CODATA 2018 atomic mass constant
# Molecular masses (amu) of the MSIS species in pymsis output order N2, O2, O, He,
# H, Ar, N, anomalous O, NO (IUPAC standard atomic weights).
_MSIS_SPECIES_AMU = np.array([28.0134, 31.9988, 15.9994, 4.002602, 1.00794,
                              39.948, 14.0067, 15.9994, 30.0061])


@njit(cache=True)
def msis_gas_kernel(raw, amu, out):
    """Density (kg/m^3), temperature (K) and mean molecular mass (kg) of each row of
    pymsis output (n, 11) into out (3, n): the mass is sum(n_i m_i) / sum(n_i) over the
    species number densities, NaN (species not modelled) counted as zero."""
    for k in range(raw.shape[0]):
        n_total = 0.0
        n_mass = 0.0
        for i in range(9):
            n_i = np.float64(raw[k, 1 + i])
            if n_i == n_i:
                n_total += n_i
                n_mass += n_i * amu[i]
        out[0, k] = raw[k, 0]
        out[1, k] = raw[k, 10]
        out[2, k] = n_mass * _AMU_KG / n_total


_UNIX_US_AT_J2000 = 946_728_000_000_000     # 2000-01-01T12:00 UTC in microseconds since 1970
_MSIS2_LIBRARIES = {"2.0": "msis20f", "2.1": "msis21f", "2": "msis21f"}


@intrinsic
def _call_fortran10(typingctx, fn, a0, a1, a2, a3, a4, a5, a6, a7, a8, a9):
    """Call the compiled routine at address ``fn`` with ten pointer arguments (addresses
    as integers): a Fortran subroutine's by-reference arguments."""
    args = (fn, a0, a1, a2, a3, a4, a5, a6, a7, a8, a9)
    if not all(isinstance(t, types.Integer) for t in args):
        return None

    def codegen(context, builder, signature, llargs):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p] * 10)
        f = builder.inttoptr(llargs[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(x, i8p) for x in llargs[1:]])
        return context.get_dummy_value()
    return types.void(*args), codegen


@njit(cache=True)
def day_of_year_kernel(days_since_1970):
    """Day of the year (1 = 1 January) of a day counted from 1970-01-01, proleptic
    Gregorian calendar (H. Hinnant's civil-from-days algorithm, floor division)."""
    z = days_since_1970 + 719468                    # days since 0000-03-01
    era = z // 146097
    doe = z - era * 146097                          # [0, 146096]
    yoe = (doe - doe // 1460 + doe // 36524 - doe // 146096) // 365
    doy_mar = doe - (365 * yoe + yoe // 4 - yoe // 100)   # days since 1 March, [0, 365]
    # 1 March is day 60 (61 in a leap year) of the calendar year that contains it;
    # January and February (doy_mar >= 306) belong to the next calendar year
    if doy_mar >= 306:
        return doy_mar - 306 + 1
    y = yoe + era * 400                             # the calendar year of this 1 March
    leap = (y % 4 == 0 and y % 100 != 0) or y % 400 == 0
    return doy_mar + 60 + (1 if leap else 0)


@njit(cache=True)
def msis_pair_kernel(fn_address, jd_utc, lat_deg, lon_deg, alt_m, dh_m, f107, f107a, ap):
    """NRLMSIS 2.x at alt_m and alt_m + dh_m (one place and instant) through the model's
    compiled routine (pymsis's pymsiscalc, at ``fn_address``): (rho0, rho1, T0, T1, m0,
    m1), density (kg/m^3), temperature (K), mean molecular mass (kg).

    The inputs are pymsis.calculate's for datetime64_from_jd_utc(jd_utc), bit for bit:
    float32, day of year and whole UT seconds of the microsecond-rounded date, the same
    F10.7, F10.7a and Ap in all seven slots; the mass as msis_gas_kernel. The caller
    owns the model's switches (MsisPointEvaluator.prepare) and holds the GIL (the model
    keeps global state)."""
    n = 2
    buf = np.empty(7 * n + 7 * n + 11 * n, dtype=np.float32)    # columns, ap (n, 7), output (n, 11)
    count = np.empty(1, dtype=np.int32)
    count[0] = n
    us = np.int64(np.rint((jd_utc - 2451545.0) * 86400e6)) + _UNIX_US_AT_J2000
    sec = us // 1_000_000
    day = sec // 86400
    doy = day_of_year_kernel(day)
    ut = sec - 86400 * day
    for k in range(n):
        buf[k] = doy
        buf[n + k] = ut
        buf[2 * n + k] = lon_deg
        buf[3 * n + k] = lat_deg
        buf[4 * n + k] = (alt_m + dh_m * k) / 1e3
        buf[5 * n + k] = f107
        buf[6 * n + k] = f107a
    for j in range(7 * n):
        buf[7 * n + j] = ap
    b = buf.ctypes.data
    w = 4 * n                                   # bytes per float32 column
    _call_fortran10(fn_address, b, b + w, b + 2 * w, b + 3 * w, b + 4 * w, b + 5 * w, b + 6 * w,
                    b + 7 * w, b + 14 * w, count.ctypes.data)
    raw = buf[14 * n:].reshape((11, n)).T          # Fortran order (n, 11)
    out = np.empty((3, n))
    msis_gas_kernel(raw, _MSIS_SPECIES_AMU, out)
    return out[0, 0], out[0, 1], out[1, 0], out[1, 1], out[2, 0], out[2, 1]


class MsisPointEvaluator:
    """NRLMSIS 2.x at one place and instant, at alt and alt + dh, called straight into
    pymsis's compiled model (msis_pair_kernel): the plant's density refresh, run from
    the compiled tick (its address and the activity live in the plant's block).

    pymsis.calculate spends ~40 us a call (more with cold caches) in input handling
    around a model call of a few us; the kernel lays the inputs out itself, equal to
    pymsis.calculate's bit for bit, so the output is identical
    (tests/unit/test_env_atmosphere.py). The model's switches are global to its
    library: ``prepare()`` re-initialises them if another user changed them (as
    pymsis.calculate itself does); call it before stepping."""

    def __init__(self, spec):
        import ctypes

        from pymsis import msis as _pymsis

        if str(spec.version) not in _MSIS2_LIBRARIES:
            raise ValueError(f"MsisPointEvaluator: NRLMSIS 2.x only (version {spec.version!r})")
        self.spec = spec
        self._lib = getattr(_pymsis, _MSIS2_LIBRARIES[str(spec.version)])
        self._parm = _pymsis._MSIS_PARAMETER_PATH
        self._lock = _pymsis._lock
        self._options = _pymsis.create_options() if spec.options is None else list(spec.options)
        # the loaded extension's own routine (dlopen returns the loaded library)
        self.fn_address = ctypes.cast(ctypes.CDLL(self._lib.__file__).pymsiscalc_, ctypes.c_void_p).value
        self.prepare()

    @staticmethod
    def supports(spec) -> bool:
        from plant.environment.atmosphere import MsisAtmosphere   # the specs import this module

        return isinstance(spec, MsisAtmosphere) and str(spec.version) in _MSIS2_LIBRARIES

    def prepare(self) -> None:
        """The model's switches are this spec's (pymsis.calculate's own check)."""
        lib = self._lib
        if lib._last_used_options is self._options:
            return
        with self._lock:
            if lib._last_used_options != self._options:
                lib.pyinitswitch(self._options, parmpath=self._parm)
            lib._last_used_options = self._options

    def __call__(self, jd_utc: float, lat_deg: float, lon_deg: float, alt_m: float, dh_m: float = 1000.0):
        """(rho0, rho1, T0, T1, m0, m1) at alt_m and alt_m + dh_m (msis_pair_kernel)."""
        if not all(math.isfinite(x) for x in (jd_utc, lat_deg, lon_deg, alt_m, dh_m)):
            raise ValueError("Input data has non-finite values, all input data must be valid.")
        self.prepare()
        s = self.spec
        with self._lock:
            return msis_pair_kernel(self.fn_address, jd_utc, lat_deg, lon_deg, alt_m, dh_m,
                                    s.f107_sfu, s.f107a_sfu, s.ap)
