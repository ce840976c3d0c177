"""Process-global MuJoCo callbacks dispatching to per-model PAM physics.

MuJoCo's ``mjcb_*`` hooks are process-global, but each call receives the
caller's own ``MjModel`` and ``MjData``.  One set of dispatchers is installed
once; each looks the model up in a registry and forwards to that model's
:class:`~pamtwin.twin.kernels.PamPhysics`, so two twins with different parameters
in one process never see each other's physics.  Models with no registered
physics get zero from every hook.

The hooks used: ``mjcb_control`` (called once per forward evaluation, RK4
stages included, just before actuation: evaluates every muscle),
``mjcb_act_dyn`` and ``mjcb_act_bias`` (return the cached pressure-state
rate and muscle force per actuator) and ``mjcb_sensor`` (pressure sensors).
pamtwin owns all four; a program that needs its own control hook should
call it from its controller loop instead.

Compiling a model while user-actuator callbacks are installed fails (MuJoCo
issue #1014), so every compile in pamtwin goes through :func:`compile_spec`,
which removes the hooks for the duration of the compile.  Every call that
may enter the hooks (``mj_step``, ``mj_forward`` on a twin) holds
:data:`LOCK`, and so does the compile: twins can be created and closed in
one thread while others step.

The native kernel (``sim.kernel: native``, :mod:`pamtwin.twin.native`)
brings hooks of its own, C functions that dispatch by the model's address to
the parameters registered there.  While any native model is registered
those are installed instead of the Python dispatchers, and they hand every
model they do not know to the Python dispatchers below, through ctypes
(:func:`_install`): twins of both kernels can live in one process.  Only
the Python kernel's twins then pay a ctypes call per hook.
"""
from __future__ import annotations

import contextlib
import math
import threading

import mujoco

_REGISTRY: dict[int, object] = {}
#: Held while MuJoCo may call the hooks (stepping or a forward pass of a twin) and
#: while the hooks are taken off to compile: a compile in one thread then waits
#: for a step in flight in another, instead of unhooking it halfway (which gave
#: wrong trajectories and "py_mjcb_act_dyn is null").  One uncontended
#: acquire per control period; stepping is serialized across threads, which
#: costs little since the physics runs in Python callbacks under the GIL anyway.
LOCK = threading.RLock()
_installed = False


def _act_dyn(m, d, i):
    ph = _REGISTRY.get(id(m))
    return ph.act_dot(d, i) if ph is not None else 0.0


def _act_bias(m, d, i):
    ph = _REGISTRY.get(id(m))
    return ph.bias(d, i) if ph is not None else 0.0


def _control(m, d):
    ph = _REGISTRY.get(id(m))
    if ph is not None and not ph.eval_in_dyn:
        ph.control(d)


def _sensor(m, d, stage):
    ph = _REGISTRY.get(id(m))
    if ph is not None:
        ph.sensor(d, stage)


# ---- the Python dispatchers as C callbacks, for the native hooks' models of the Python kernel ----
_BY_ADDRESS: dict[int, object] = {}     # the Python kernels by MjModel._address
_NATIVE: set[int] = set()               # id() of the models the native kernel runs
_FALLBACKS: tuple = ()


def _own_data(ph, d_addr):
    """The Python kernel's own MjData if ``d_addr`` is its address (a Python kernel evaluates no other)."""
    return ph.data if ph.data._address == d_addr else None


def _fb_act_dyn(m_addr, d_addr, i):
    ph = _BY_ADDRESS.get(m_addr)
    if ph is None:
        return 0.0
    d = _own_data(ph, d_addr)
    return ph.act_dot(d, i) if d is not None else math.nan     # a foreign MjData: the Python kernel refuses it


def _fb_act_bias(m_addr, d_addr, i):
    ph = _BY_ADDRESS.get(m_addr)
    if ph is None:
        return 0.0
    d = _own_data(ph, d_addr)
    return ph.bias(d, i) if d is not None else math.nan


def _fb_control(m_addr, d_addr):
    ph = _BY_ADDRESS.get(m_addr)
    if ph is not None and not ph.eval_in_dyn:
        d = _own_data(ph, d_addr)
        if d is not None:
            ph.control(d)


def _fb_sensor(m_addr, d_addr, stage):
    ph = _BY_ADDRESS.get(m_addr)
    if ph is not None:
        d = _own_data(ph, d_addr)
        if d is not None:
            ph.sensor(d, stage)


def _install() -> None:
    global _installed, _FALLBACKS
    if _NATIVE:
        from pamtwin.twin import native
        lib = native.library()
        if not _FALLBACKS:
            _FALLBACKS = (native.ACT(_fb_act_dyn), native.ACT(_fb_act_bias), native.GENERIC(_fb_control),
                          native.SENSOR(_fb_sensor))
        lib.pam_set_fallbacks(*_FALLBACKS)
        cb = native.callbacks()
        mujoco.set_mjcb_act_dyn(cb["act_dyn"])
        mujoco.set_mjcb_act_bias(cb["act_bias"])
        mujoco.set_mjcb_sensor(cb["sensor"])
        # the native kernel evaluates every muscle in the control hook, whatever the order of the others
        mujoco.set_mjcb_control(cb["control"])
        _installed = True
        return
    mujoco.set_mjcb_act_dyn(_act_dyn)
    mujoco.set_mjcb_act_bias(_act_bias)
    mujoco.set_mjcb_sensor(_sensor)
    # the control hook is needed only where MuJoCo does not run all dyn callbacks first
    mujoco.set_mjcb_control(None if _ORDER else _control)
    _installed = True


def _remove() -> None:
    global _installed
    mujoco.set_mjcb_act_dyn(None)
    mujoco.set_mjcb_act_bias(None)
    mujoco.set_mjcb_sensor(None)
    mujoco.set_mjcb_control(None)
    _installed = False


_PROBE_XML = """<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1" mass="1"/></body></worldbody>
<actuator><general joint="j" dyntype="user" biastype="user"/><general joint="j" dyntype="user" biastype="user"/></actuator>
</mujoco>"""


def dyn_runs_before_bias() -> bool:
    """Whether this MuJoCo runs every actuator's dyn callback before any bias callback.

    Probed once per process on a two-actuator model of its own (compiled
    with the hooks removed), with recording hooks; the dispatchers are put
    back afterwards.
    """
    global _ORDER
    if _ORDER is None:
        calls: list[str] = []
        with LOCK:
            probe = model_from_xml(_PROBE_XML)
            was = _installed
            mujoco.set_mjcb_act_dyn(lambda m, d, i: calls.append("dyn") or 0.0)
            mujoco.set_mjcb_act_bias(lambda m, d, i: calls.append("bias") or 0.0)
            mujoco.set_mjcb_control(None)
            try:
                mujoco.mj_forward(probe, mujoco.MjData(probe))
            finally:
                _ORDER = bool(calls) and "dyn" in calls and "bias" in calls and \
                    max(i for i, c in enumerate(calls) if c == "dyn") < min(i for i, c in enumerate(calls) if c == "bias")
                if was:
                    _install()
                else:
                    _remove()
    return _ORDER


_ORDER: bool | None = None


def register(model: mujoco.MjModel, physics) -> None:
    """Attach ``physics`` to ``model`` and make sure the dispatchers are installed.

    A native physics (``physics.native``) goes into the C kernel's registry under
    the model's address; the C hooks replace the Python dispatchers while any is there.
    """
    with LOCK:
        unregister(model)
        was_native = bool(_NATIVE)
        _REGISTRY[id(model)] = physics
        if getattr(physics, "native", False):
            from pamtwin.twin import native
            native.attach(model._address, physics.native_params)
            _NATIVE.add(id(model))
        else:
            _BY_ADDRESS[model._address] = physics
        if not _installed or was_native != bool(_NATIVE):
            _install()


def unregister(model: mujoco.MjModel) -> None:
    """Detach a model's physics; the hooks are removed when no model is left."""
    with LOCK:
        ph = _REGISTRY.pop(id(model), None)
        if ph is None:
            if not _REGISTRY and _installed:
                _remove()
            return
        was_native = bool(_NATIVE)
        if id(model) in _NATIVE:
            from pamtwin.twin import native
            native.detach(model._address)
            _NATIVE.discard(id(model))
        elif _BY_ADDRESS.get(model._address) is ph:
            del _BY_ADDRESS[model._address]
        if not _REGISTRY:
            if _installed:
                _remove()
        elif was_native != bool(_NATIVE) and _installed:
            _install()


@contextlib.contextmanager
def hooks_removed():
    """Temporarily remove the hooks (needed around any model compile)."""
    with LOCK:
        was = _installed
        if was:
            _remove()
        try:
            yield
        finally:
            if was:
                _install()


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile an ``MjSpec`` with the hooks removed."""
    with hooks_removed():
        return spec.compile()


def model_from_xml(xml: str) -> mujoco.MjModel:
    """Compile an MJCF string with the hooks removed."""
    with hooks_removed():
        return mujoco.MjModel.from_xml_string(xml)
