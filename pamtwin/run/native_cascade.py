"""The cascade's step in C in the closed loop (``controller.runtime: native``).

The C is the exported controller itself (``controllers/deploy``: the
templates ``pam_cascade.h`` and ``pam_cascade.c``, and the data header
:func:`controllers.deploy.c_data_header` writes from the run's design),
joined into one translation unit with a small entry point of its own
(:data:`ENTRY`), compiled with the native PAM kernel's build helper
(:func:`pamtwin.twin.native.build`: the system compiler, the per-user cache
keyed by a hash of the source, written beside its name then renamed) and
loaded with ctypes.

Why one library per design, not one library taking the design's numbers at
init: the code that runs is then the exported code, byte for byte, the one
``tests/test_deploy.py`` pins to the Python cascade, with its array sizes
fixed at compile time; a library taking a struct would need a second copy
of the step reading every constant through a pointer, with maximum sizes.
A design is compiled once per machine (the cache keeps it; about half a
second the first time), and a run uses one design.

One control period is one C call with no argument conversion
(:meth:`NativeCascade.period`): the measurement goes into a ctypes array,
the C reads the reference and its preview from the run's precomputed
reference (a pointer to the driver's array) and writes the outputs beside
the inputs.

Where no library can be built (no compiler, a read-only cache...),
:func:`native_cascade` returns ``None`` after one line on stderr, once per
process, and the closed loop runs the Python cascade.

The C repeats the Python cascade's operations in order, but for one: the
GPC's preview sum ``K . w``, which numpy hands to its BLAS (``ddot``, adding
in an order of its own).  :func:`host_dot` finds that same function in the
BLAS library numpy loaded (checked against ``numpy.dot`` on random vectors)
and the C calls it through the ``PAM_CASCADE_DOT`` hook of the exported
step: the native cascade then gives the Python cascade's bits over whole
runs (:attr:`NativeCascade.exact`), with the first-order pressure
controller that every scenario's pole region gives (a higher-order one,
built by hand, sums its state-space products in another order than numpy).  Where it is not found (another BLAS),
the C adds in its own order and agrees to rounding (about 1e-11 of each
command's range over a run); without preview it agrees bit for bit anyway.
That is why ``controller.runtime`` defaults to ``native`` only where the
step is exact: the scenario hashes are those of the Python cascade.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import pathlib
import sys
import tempfile
import threading

import numpy as np

from controllers.errors import config_error

__all__ = ["NativeCascade", "native_cascade", "translation_unit", "why"]

#: The entry point appended to the exported step: one control period from a flat array of doubles.
ENTRY = r"""
/* ---- pamtwin's closed loop: one control period per call (pamtwin.run.native_cascade) ---- */
typedef struct {
    pam_cascade_state *state;
    const double *ref;        /* the run's reference, rad, one value per control period */
    long long n_ref;
    long long horizon;        /* preview values given to the step (0: none) */
    double *io;               /* in: k, t, angle, p1, p2; out (from IO_OUT): the outputs, mode, status */
} pam_cascade_call;

#define IO_OUT 8

size_t pam_cascade_state_size(void) { return sizeof(pam_cascade_state); }
size_t pam_cascade_call_size(void) { return sizeof(pam_cascade_call); }

void pam_cascade_call_reset(pam_cascade_call *c, double angle_rad, double p1_pa, double p2_pa)
{
    pam_cascade_reset(c->state, angle_rad, p1_pa, p2_pa);
}

int pam_cascade_period(pam_cascade_call *c)
{
    double *io = c->io, *o = io + IO_OUT;
    long long k = (long long)io[0];
    long long nf = c->n_ref - k - 1;
    pam_cascade_output out;
    int rc;
    if (k < 0 || nf < 0)
        return -1;
    if (nf > c->horizon)
        nf = c->horizon;
    rc = pam_cascade_step(c->state, io[1], c->ref[k], nf > 0 ? c->ref + k + 1 : NULL, (size_t)nf,
                          io[2], io[3], io[4], &out);
    o[0] = out.u1_v;
    o[1] = out.u2_v;
    o[2] = out.p1_ref_pa;
    o[3] = out.p2_ref_pa;
    o[4] = out.tau_ref_nm;
    o[5] = out.v_rad_s2;
    o[6] = out.v1_pa_s;
    o[7] = out.v2_pa_s;
    o[8] = out.angle_rate_rad_s;
    o[9] = (double)out.allocation_mode;
    o[10] = (double)rc;
    return rc;
}
"""

#: Put before the exported step: its preview sum through a host's dot product where one is given
#: (:func:`host_dot`: numpy's own), else in the exported C's order.
DOT = r"""
typedef double (*pam_dot_fn)(long long n, const double *x, long long incx, const double *y, long long incy);
static pam_dot_fn pam_host_dot = 0;
static double pam_dot(int n, const double *x, const double *y)
{
    double acc = 0.0;
    int i;
    if (pam_host_dot)
        return pam_host_dot((long long)n, x, 1, y, 1);
    for (i = 0; i < n; ++i)
        acc += x[i] * y[i];
    return acc;
}
#define PAM_CASCADE_DOT(n, x, y) pam_dot((n), (x), (y))
void pam_cascade_set_dot(pam_dot_fn f) { pam_host_dot = f; }
"""

IO_OUT = 8
_MODES = {0: "free", 1: "shifted_mean", 2: "torque_saturated", -1: "none"}

_lock = threading.Lock()
_libs: dict[str, ctypes.CDLL] = {}
_why: str | None = None
_told = False


class _Call(ctypes.Structure):
    _fields_ = [("state", ctypes.c_void_p), ("ref", ctypes.c_void_p), ("n_ref", ctypes.c_longlong),
                ("horizon", ctypes.c_longlong), ("io", ctypes.c_void_p)]


def _strip_includes(text: str, names: tuple[str, ...]) -> str:
    return "\n".join(line for line in text.splitlines()
                     if not (line.startswith("#include") and any(f'"{n}"' in line for n in names))
                     and not line.startswith("#define PAM_CASCADE_DATA_DEFINE")) + "\n"


def translation_unit(ctrl) -> str:
    """The C of ``ctrl``'s step in one file: its data header, the exported header and step, :data:`ENTRY`."""
    from controllers.deploy import c_data_header, cascade_document, template_text
    locals_ = ("pam_cascade_data.h", "pam_cascade.h")
    return ("/* pamtwin: the exported cascade of one design, in one translation unit */\n"
            "#define PAM_CASCADE_DATA_DEFINE\n"
            + DOT
            + c_data_header(cascade_document(ctrl))
            + _strip_includes(template_text("pam_cascade.h"), locals_)
            + _strip_includes(template_text("pam_cascade.c"), locals_)
            + ENTRY)


def _library(source: str) -> ctypes.CDLL:
    from pamtwin.twin import native
    key = hashlib.sha256(source.encode()).hexdigest()[:20]
    lib = _libs.get(key)
    if lib is not None:
        return lib
    with _lock:
        lib = _libs.get(key)
        if lib is not None:
            return lib
        folder = native.cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"pam_cascade-{key}.c"
        if not path.is_file() or path.read_text() != source:
            fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=folder)
            try:
                with os.fdopen(fd, "w") as f:
                    f.write(source)
                os.replace(tmp, path)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        lib = ctypes.CDLL(str(native.build(path, folder, name="pam_cascade")))
        lib.pam_cascade_state_size.restype = ctypes.c_size_t
        lib.pam_cascade_call_size.restype = ctypes.c_size_t
        lib.pam_cascade_call_reset.argtypes = [ctypes.POINTER(_Call), ctypes.c_double, ctypes.c_double,
                                               ctypes.c_double]
        lib.pam_cascade_call_reset.restype = None
        lib.pam_cascade_period.argtypes = None     # called with a prepared byref() only: no conversion
        lib.pam_cascade_period.restype = ctypes.c_int
        if lib.pam_cascade_call_size() != ctypes.sizeof(_Call):
            raise RuntimeError("the cascade library's call record does not match pamtwin.run.native_cascade")
        lib.pam_cascade_set_dot.argtypes = [ctypes.c_void_p]
        lib.pam_cascade_set_dot.restype = None
        dot = host_dot()
        lib.exact = dot is not None        # the preview sum gives numpy's bits
        # always set (NULL: the C's own sum): a library loaded again is the same one, with its pointer
        lib.pam_cascade_set_dot(None if dot is None else ctypes.cast(dot, ctypes.c_void_p).value)
        _libs[key] = lib
        return lib


_DOT = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p,
                        ctypes.c_longlong)
_host_dot: list = []      # [the function, or None] once looked for


def host_dot():
    """numpy's own dot product of two float64 vectors (its BLAS ``ddot`` with 64-bit sizes), as a C function
    pointer, or ``None`` where it is not found or does not give ``numpy.dot``'s bits on a check."""
    if _host_dot:
        return _host_dot[0]
    found = None
    folder = pathlib.Path(np.__file__).parent
    paths = sorted(folder.parent.glob("numpy.libs/*openblas*")) + sorted(folder.glob(".dylibs/*openblas*"))
    for path in paths:
        try:
            lib = ctypes.CDLL(str(path))
        except OSError:
            continue
        for name in ("scipy_cblas_ddot64_", "cblas_ddot64_"):
            fn = getattr(lib, name, None)
            if fn is not None:
                found = _DOT(ctypes.cast(fn, ctypes.c_void_p).value)
                break
        if found is not None:
            break
    if found is not None:
        rng = np.random.default_rng(0)
        for n in (1, 2, 3, 8, 31, 60, 300, 301, 1000, 2000):
            for _ in range(5):
                x, y = rng.standard_normal(n), rng.standard_normal(n)
                ref = float(x.dot(y))
                if ref != float(x @ y) or found(n, x.ctypes.data, 1, y.ctypes.data, 1) != ref:
                    found = None
                    break
            if found is None:
                break
    _host_dot.append(found)
    return found


def why() -> str | None:
    """Why the last native cascade could not be built (``None`` if it was)."""
    return _why


def refusal(ctrl) -> str | None:
    """Why ``ctrl`` cannot run in C (one line), or ``None``."""
    from controllers import CascadeController
    if not isinstance(ctrl, CascadeController):
        return f"the C step is the GPC cascade's; this controller is a {type(ctrl).__name__}"
    if ctrl.torque_loop.loop_break is not None:
        return "a loop break (margin analysis) has no C counterpart"
    return None


def native_cascade(ctrl, reference_rad: np.ndarray, horizon: int) -> "NativeCascade | None":
    """The C step of ``ctrl`` over the reference ``reference_rad`` (preview ``horizon`` values), built at
    first use; ``None`` where it cannot be built (then one line on stderr, once per process).

    Raises ``ControllerConfigError`` for a controller the C cannot hold (:func:`refusal`).
    """
    global _why, _told
    no = refusal(ctrl)
    if no is not None:
        raise config_error("runtime", "native", f"'python' ({no})")
    try:
        lib = _library(translation_unit(ctrl))
    except Exception as exc:   # no compiler, a read-only cache...: the Python cascade runs
        _why = (str(exc).splitlines() or [type(exc).__name__])[0] or type(exc).__name__
        if not _told:
            _told = True
            print(f"pamtwin: the native cascade is unavailable ({_why}); the closed loop runs the Python cascade",
                  file=sys.stderr)
        return None
    _why = None
    return NativeCascade(lib, ctrl, reference_rad, horizon)


class NativeCascade:
    """The C step of one controller design over one run's reference.

    :meth:`period` is the closed loop's call (inputs and outputs in :attr:`io`);
    :meth:`step` is the Python cascade's interface (a :class:`controllers.CascadeOutput`), for tests.
    """

    def __init__(self, lib: ctypes.CDLL, ctrl, reference_rad: np.ndarray, horizon: int):
        self.lib = lib
        self.ctrl = ctrl
        self.ref = np.ascontiguousarray(reference_rad, dtype=float)   # kept alive: the C reads it
        self.state = ctypes.create_string_buffer(lib.pam_cascade_state_size())
        self.io = (ctypes.c_double * (IO_OUT + 11))()
        self.call = _Call(ctypes.addressof(self.state), self.ref.ctypes.data, len(self.ref), int(horizon),
                          ctypes.addressof(self.io))
        self.ref_call = ctypes.byref(self.call)
        self.run = lib.pam_cascade_period
        #: whether its outputs are the Python cascade's bits (the preview sum through numpy's own dot)
        #: and a first-order pressure controller (the C's general state-space sums differ from numpy's in order)
        self.exact = bool(getattr(lib, "exact", False)) and np.asarray(ctrl.torque_loop.loop1.A).shape == (1, 1)

    def reset(self, angle_rad: float, p1_pa: float, p2_pa: float) -> None:
        self.lib.pam_cascade_call_reset(self.ref_call, angle_rad, p1_pa, p2_pa)

    def period(self, k: int, t: float, angle: float, p1: float, p2: float) -> list[float]:
        """Period ``k``: ``[u1, u2, p1_ref, p2_ref, tau_ref]``; raises as the Python cascade would."""
        io = self.io
        io[0:5] = (k, t, angle, p1, p2)
        rc = self.run(self.ref_call)
        if rc:
            self._failed(rc, angle)
        return io[IO_OUT:IO_OUT + 5]

    def check(self, rc: int) -> None:
        """Raise as :meth:`period` would for the return code ``rc`` of a period run on :attr:`io` from C
        (``pam_batch_period``: the inputs are in ``io``)."""
        if rc:
            self._failed(rc, self.io[2])

    def _failed(self, rc: int, angle: float) -> None:
        o = self.io[IO_OUT:IO_OUT + 11]
        if rc < 0:
            raise IndexError(f"control period {int(self.io[0])}: beyond the reference ({len(self.ref)} values)")
        if math.isfinite(o[2]) and math.isfinite(o[3]):
            return       # only a valve command is not finite: the Python cascade returns it as it is
        if not (math.isfinite(o[5]) and math.isfinite(angle)):
            raise config_error("v_rad_s2/angle_rad", (o[5], angle), "finite numbers")
        if not math.isfinite(o[4]):
            raise config_error("tau_nm", o[4], "a finite number")
        raise config_error("force_per_pa(s1, s2)", "not positive",
                           "positive force gains (muscle lengths inside the force-law range)")

    def step(self, k: int, t: float, angle: float, p1: float, p2: float):
        """Period ``k`` as a :class:`controllers.CascadeOutput` (the reference is the run's ``ref[k]``)."""
        from controllers.cascade import CascadeOutput
        self.period(k, t, angle, p1, p2)
        o = self.io[IO_OUT:IO_OUT + 11]
        return CascadeOutput(*o[:9], _MODES[int(o[9])])
