"""The PAM physics in C (``pam_kernel.c``), built at first use and installed as MuJoCo's callbacks.

Why C callbacks through ctypes, not an engine plugin: the physics is the
twin's actuator dynamics and forces, which MuJoCo's ``mjcb_act_dyn`` /
``mjcb_act_bias`` hooks take as they are, and the Python bindings install a
ctypes function pointer as the hook itself (called from C, no Python in the
step).  An actuator plugin would need the plugin's own compiled
registration, its config strings in the MJCF and a change of every PAM
actuator's type, and would move the twin's state layout into plugin state;
the callbacks keep the model the Python kernel uses (bias type aside), and
``mujoco.batch.Batch`` accepts C callbacks too.

Build: the C source ships with the package; it is compiled with the system C
compiler (``$CC`` or ``cc``) against the headers in the MuJoCo wheel, once per
source, MuJoCo version and compiler, into a per-user cache folder
(``$PAMTWIN_CACHE``, else ``$XDG_CACHE_HOME/pamtwin``, else
``~/.cache/pamtwin``): written beside its final name, then renamed, so a
concurrent process never loads half a library.  ``-ffp-contract=off`` keeps
the compiler from fusing multiply-adds, so the C gives the Python kernel's
bits.  Where no library can be built, :func:`library` returns ``None`` and
the twin runs on the Python kernel (one line on stderr, once per process).

Parameters: :func:`pack` fills a :class:`PamParams` (the C ``pam_params``)
from the Python kernel of the same twin (so both use the constants that the
law functions computed), and :func:`attach` copies it into the C registry
under the model's address.  The model is never written while stepping: each
evaluation's rates and forces, and the prescribed pressures, are in the
MjData's ``userdata`` (:func:`userdata_size` values from the model's own
``nuserdata``; the twin adds them to its spec).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading

import mujoco

SOURCE = pathlib.Path(__file__).with_name("pam_kernel.c")
FLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
MAXM, MAXCURVE, MAXSENSOR, STRIDE = 16, 64, 64, 8

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_tried = False
_why: str | None = None
_told = False

_I, _D = ctypes.c_int, ctypes.c_double


class PamParams(ctypes.Structure):
    """The C ``pam_params`` (pam_kernel.c), field for field."""
    _fields_ = [(n, _I) for n in ("nm", "bench", "udadr", "nu", "curve", "ncurve", "lugre", "jf_id", "jf_adr",
                                  "sensor_at_valve", "nsensor", "elastic")] + \
        [(n, _I * MAXM) for n in ("ids", "actadr", "two_node", "node", "spool", "sensor", "braid", "length", "size")] + \
        [("sensor_adr", _I * MAXSENSOR), ("sensor_k", _I * MAXSENSOR), ("iso", _I)] + \
        [(n, _D) for n in ("p0", "ps", "gamma", "rt", "b", "u0", "span", "umax", "kflow", "r_lam", "f_lam",
                           "h", "wn", "zeta", "kleak", "tau_sensor", "f0", "f1", "kh", "cv", "kt", "ct", "tc", "ts",
                           "vs", "s0", "s1", "s2")] + \
        [("vc", _D * 4), ("fc", _D * 6), ("phi", _D * 6), ("psi", _D * 6),
         ("fck", (_D * 6) * MAXM), ("hck", (_D * 3) * MAXM)] + \
        [(n, _D * MAXM) for n in ("offset", "vtube", "vnode", "vref", "k_lam", "k_turb")] + \
        [(n, _D * MAXCURVE) for n in ("curve_v", "curve_x", "curve_slope")]


ACT = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
GENERIC = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
SENSOR = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)


def cache_dir() -> pathlib.Path:
    base = os.environ.get("PAMTWIN_CACHE")
    if base:
        return pathlib.Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return pathlib.Path(xdg) / "pamtwin" if xdg else pathlib.Path.home() / ".cache" / "pamtwin"


def _compiler() -> tuple[str, str]:
    cc = os.environ.get("CC", "cc")
    path = shutil.which(cc)
    if path is None:
        raise RuntimeError(f"no C compiler ({cc!r} not found)")
    try:
        version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise RuntimeError(f"C compiler {path} does not run: {exc}") from None
    return path, version


def build(source: pathlib.Path = SOURCE, folder: pathlib.Path | None = None, name: str = "pam_kernel") -> pathlib.Path:
    """Compile ``source`` into the cache (if not there yet) as ``NAME-KEY.so`` and return the library's path.

    ``KEY`` hashes the source's text, the MuJoCo version, the compiler and the flags; ``source``
    must be one translation unit (what it includes beside itself is not in the key)."""
    cc, version = _compiler()
    include = os.path.join(os.path.dirname(mujoco.__file__), "include")
    text = source.read_bytes()
    key = hashlib.sha256(b"\0".join([text, mujoco.__version__.encode(), cc.encode(), version.encode(),
                                     " ".join(FLAGS).encode()])).hexdigest()[:20]
    folder = folder or cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{name}-{key}.so"
    if target.is_file():
        return target
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        res = subprocess.run([cc, *FLAGS, "-I", include, str(source), "-o", tmp, "-lm"],
                             capture_output=True, text=True, timeout=120)
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["(no message)"])[0]
            raise RuntimeError(f"{pathlib.Path(cc).name} failed: {first}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _load(path: pathlib.Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.pam_attach.argtypes = [ctypes.c_void_p, ctypes.POINTER(PamParams)]
    lib.pam_attach.restype = ctypes.c_int
    lib.pam_detach.argtypes = [ctypes.c_void_p]
    lib.pam_detach.restype = None
    lib.pam_attached.argtypes = [ctypes.c_void_p]
    lib.pam_attached.restype = ctypes.c_int
    lib.pam_userdata_size.argtypes = [ctypes.c_int]
    lib.pam_set_fallbacks.argtypes = [ACT, ACT, GENERIC, SENSOR]
    lib.pam_set_fallbacks.restype = None
    lib.pam_set_step.argtypes = [ctypes.c_void_p]
    lib.pam_set_step.restype = None
    lib.pam_period.argtypes = None      # called with a prepared byref() only (see Period): no conversion
    lib.pam_period.restype = ctypes.c_int
    lib.pam_readout.argtypes = None     # called with a prepared byref() only (see Period)
    lib.pam_readout.restype = ctypes.c_int
    lib.pam_batch_period.argtypes = None    # called with a prepared byref() only (see BatchHandle)
    lib.pam_batch_period.restype = ctypes.c_int
    if lib.pam_params_size() != ctypes.sizeof(PamParams) or lib.pam_max_muscles() != MAXM:
        raise RuntimeError("the library's pam_params does not match pamtwin.twin.native.PamParams")
    if lib.pam_period_size() != ctypes.sizeof(PeriodHandle):
        raise RuntimeError("the library's pam_period_t does not match pamtwin.twin.native.PeriodHandle")
    if lib.pam_member_size() != ctypes.sizeof(MemberRecord) or lib.pam_batch_size() != ctypes.sizeof(BatchHandle):
        raise RuntimeError("the library's pam_member_t or pam_batch_t does not match pamtwin.twin.native")
    return lib


def library() -> ctypes.CDLL | None:
    """The loaded kernel library, built on first use; ``None`` where it cannot be built (see :func:`why`)."""
    global _lib, _tried, _why
    if _tried:
        return _lib
    with _lock:
        if not _tried:
            try:
                _lib = _load(build())
            except Exception as exc:   # no compiler, no headers, a read-only home...: the Python kernel runs
                _lib, _why = None, str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            _tried = True
    return _lib


def why() -> str | None:
    """Why the native kernel is unavailable (``None`` if it is available or was not tried)."""
    return _why


def available() -> bool:
    return library() is not None


def tell_unavailable(what: str | None = None) -> None:
    """Say once per process, on one line of stderr, that the twin runs on the Python kernel (or ``what``)."""
    global _told
    if not _told:
        _told = True
        print(f"pamtwin: {what}" if what else
              f"pamtwin: the native PAM kernel is unavailable ({_why}); the twin runs on the Python kernel",
              file=sys.stderr)


def userdata_size(n_muscles: int) -> int:
    """The ``userdata`` values the kernel needs for a model of ``n_muscles`` PAM actuators."""
    return 11 * n_muscles + 2


def pack(ph, udadr: int, nu: int) -> PamParams:
    """The C parameters of a twin from its Python kernel ``ph`` (a :class:`~pamtwin.twin.kernels.PamPhysics`)."""
    from pamtwin.twin.kernels import BenchPhysics
    n = len(ph.ids)
    if n > MAXM:
        raise ValueError(f"{n} PAM actuators: the native kernel takes at most {MAXM}")
    if len(ph.curve_v) > MAXCURVE:
        raise ValueError(f"valve.opening_curve: {len(ph.curve_v)} points; the native kernel takes at most {MAXCURVE}")
    if len(ph.sensor_adr) > MAXSENSOR:
        raise ValueError(f"{len(ph.sensor_adr)} pressure sensors; the native kernel takes at most {MAXSENSOR}")
    c = PamParams()
    c.nm, c.bench, c.udadr, c.nu = n, int(isinstance(ph, BenchPhysics)), udadr, nu
    c.curve, c.ncurve = int(ph.curve), len(ph.curve_v)
    c.lugre = int(ph.lugre)
    c.jf_id = ph.jf_id
    c.jf_adr = ph.jf_adr if ph.lugre else -1
    c.sensor_at_valve, c.elastic, c.iso = int(ph.sensor_at_valve), int(ph.elastic), int(ph.iso)
    c.nsensor = len(ph.sensor_adr)
    for j, (adr, k) in enumerate(ph.sensor_adr):
        c.sensor_adr[j], c.sensor_k[j] = adr, k
    for k in range(n):
        lay = ph.layout[k]
        c.ids[k], c.actadr[k], c.two_node[k] = ph.ids[k], ph.actadr[k], int(ph.two_node[k])
        c.node[k], c.spool[k], c.sensor[k], c.braid[k], c.length[k], c.size[k] = (
            lay.node, lay.spool, lay.sensor, lay.braid, lay.length, lay.size)
        c.fck[k][:] = list(ph.fck[k])
        c.hck[k][:] = list(ph.hck[k])
        c.offset[k], c.vtube[k], c.vnode[k], c.vref[k] = ph.offset[k], ph.vtube[k], ph.vnode[k], ph.vref[k]
        c.k_lam[k], c.k_turb[k] = ph.k_lam[k], ph.k_turb[k]
    for name in ("p0", "ps", "gamma", "rt", "b", "u0", "span", "umax", "kflow", "r_lam", "f_lam", "h", "wn",
                 "zeta", "kleak", "tau_sensor", "f0", "f1", "kh", "cv", "kt", "ct"):
        setattr(c, name, float(getattr(ph, name)))
    if ph.lugre:
        for name in ("tc", "ts", "vs", "s0", "s1", "s2"):
            setattr(c, name, float(getattr(ph, name)))
    c.vc[:] = [float(x) for x in ph.vc]
    c.fc[:] = [float(x) for x in ph.fc] + [0.0] * (6 - len(ph.fc))
    c.phi[:] = [float(x) for x in ph.phi] + [0.0] * (6 - len(ph.phi))
    c.psi[:] = [float(x) for x in ph.psi] + [0.0] * (6 - len(ph.psi))
    for j, (u, x) in enumerate(zip(ph.curve_v, ph.curve_x)):
        c.curve_v[j], c.curve_x[j] = u, x
    for j, sl in enumerate(ph.curve_slope):
        c.curve_slope[j] = sl
    return c


def attach(model_address: int, params: PamParams) -> None:
    """Register ``params`` for the model at ``model_address`` (``MjModel._address``)."""
    if library().pam_attach(model_address, ctypes.byref(params)) != 0:
        raise RuntimeError("the native kernel's registry is full")


def detach(model_address: int) -> None:
    lib = library()
    if lib is not None:
        lib.pam_detach(model_address)


class PeriodHandle(ctypes.Structure):
    """The C ``pam_period_t``: what one control period of a twin needs (see :class:`Period`)."""
    _fields_ = [("m", ctypes.c_void_p), ("d", ctypes.c_void_p), ("nsub", _I), ("limit", _D), ("u", _D * MAXM),
                ("count", ctypes.c_longlong), ("control_dt", _D), ("out", _D * (3 * MAXM))]


class MemberRecord(ctypes.Structure):
    """The C ``pam_member_t``: one closed-loop member of a batch in ``pam_batch_period`` (see
    :mod:`pamtwin.batch.cascade`)."""
    _fields_ = [("m", ctypes.c_void_p), ("row", ctypes.c_longlong), ("cascade", ctypes.c_void_p),
                ("call", ctypes.c_void_p), ("io", ctypes.c_void_p), ("ref", ctypes.c_void_p),
                ("n_ref", ctypes.c_longlong), ("noise", ctypes.c_void_p), ("nnoise", _I), ("at_valve", _I),
                ("any_offset", _I), ("status", _I), ("offset", _D * MAXM)] + \
        [(n, _D) for n in ("angle_std", "p_std", "quantum", "umax", "play_width")] + \
        [("last_u", _D * MAXM), ("play", _D * MAXM), ("peak", _D), ("angle", _D), ("velocity", _D),
         ("sensed", _D * MAXM), ("trace", ctypes.c_void_p), ("pressure", _D * MAXM)]


class BatchHandle(ctypes.Structure):
    """The C ``pam_batch_t``: the members of a batch's control period and the batch's arrays."""
    _fields_ = [("members", ctypes.c_void_p), ("active", ctypes.c_void_p), ("nactive", _I), ("control", _I)] + \
        [(n, ctypes.c_void_p) for n in ("qpos", "qvel", "act", "ctrl", "alen")] + \
        [(n, ctypes.c_longlong) for n in ("sq", "sv", "sa", "sc", "sl", "k", "k0")] + [("t", _D)]


_STEP_SET = False


def _mj_step_address() -> int | None:
    """The address of ``mj_step`` in the MuJoCo library the bindings loaded (the same file, so the same copy)."""
    folder = pathlib.Path(mujoco.__file__).parent
    for path in sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")):
        try:
            return ctypes.cast(ctypes.CDLL(str(path)).mj_step, ctypes.c_void_p).value
        except (OSError, AttributeError):
            continue
    return None


class Period:
    """One control period of a native twin in one C call (``pam_period``): the commands saturated into
    ``ctrl``, the physics steps and the twin's checks, for about a fifth of what the same in Python costs."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, substeps: int, limit: float,
                 control_dt_s: float):
        global _STEP_SET
        lib = library()
        if not _STEP_SET:
            addr = _mj_step_address()
            if addr is None:
                raise RuntimeError("mj_step not found beside the MuJoCo bindings")
            lib.pam_set_step(ctypes.c_void_p(addr))
            _STEP_SET = True
        self.handle = PeriodHandle(model._address, data._address, substeps, limit)
        self.handle.control_dt = control_dt_s
        self.u = self.handle.u
        self.out = self.handle.out
        self.run = lib.pam_period
        self.read = lib.pam_readout       # the readout at the current state (Twin._read), into ``out``
        self.ref = ctypes.byref(self.handle)
        self.model, self.data = model, data     # the handle holds their addresses: keep them alive


def callbacks() -> dict:
    """The library's callbacks, as ctypes function pointers the ``mujoco.set_mjcb_*`` setters take."""
    lib = library()
    return {"act_dyn": lib.pam_act_dyn, "act_bias": lib.pam_act_bias, "control": lib.pam_control,
            "sensor": lib.pam_sensor}
