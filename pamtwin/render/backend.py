"""The GL backend: which one this process has, probing the others, the render child process.

MuJoCo binds its GL backend when ``mujoco`` is first imported (``MUJOCO_GL``).
:func:`probe_backend` tries one in a short subprocess; :func:`run_child`
runs a render job in a child process (``python -m pamtwin.render``) started
with a given backend.  See :mod:`pamtwin.render` for the order in which
backends are tried.
"""
from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import mujoco

from pamtwin.errors import PamtwinError

BACKENDS = ("egl", "osmesa")
BACKENDS_ENV = "PAMTWIN_RENDER_BACKENDS"
#: Set in the render child's environment.
CHILD_ENV = "PAMTWIN_RENDER_CHILD"
GL_PACKAGES = "libegl1 libgl1 libosmesa6"


class RenderError(PamtwinError, RuntimeError):
    """A render request that cannot be carried out (bad option, size, camera, output...)."""


class GLUnavailable(RenderError):
    """No OpenGL context can be created with this process's backend."""



def process_backend() -> str:
    """The GL backend mujoco bound in this process: 'egl', 'osmesa', 'glfw', ... or 'none'."""
    cls = getattr(mujoco, "GLContext", None)
    if cls is None:
        cls = getattr(getattr(mujoco, "gl_context", None), "GLContext", None)
    mod = getattr(cls, "__module__", "") or ""
    parts = mod.split(".")
    if len(parts) >= 2 and parts[0] == "mujoco" and parts[1] in ("egl", "osmesa", "glfw", "cgl", "wgl"):
        return parts[1]
    return "none"  # no backend, or the placeholder mujoco installs when the backend's import failed


def backend_order() -> tuple[str, ...]:
    text = os.environ.get(BACKENDS_ENV, "").strip()
    if not text:
        return BACKENDS
    out = tuple(b.strip().lower() for b in text.split(",") if b.strip())
    bad = [b for b in out if b not in BACKENDS]
    if bad or not out:
        raise RenderError(f"{BACKENDS_ENV} = {text!r}: must be a comma list of {', '.join(BACKENDS)}")
    return out


def backend_env(backend: str) -> dict:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    return env


_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><visual><global offwidth="32" offheight="32"/></visual>'
                                   '<worldbody><geom type="sphere" size="1"/></worldbody></mujoco>')
r = mujoco.Renderer(m, 32, 32)
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r.update_scene(d)
r.render()
r.close()
print("ok")
"""
_probe_cache: dict[str, tuple[bool, str]] = {}


def probe_backend(backend: str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Can a fresh process render with ``MUJOCO_GL=backend``?  ``(ok, reason)``; cached per process."""
    if backend in _probe_cache:
        return _probe_cache[backend]
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE], env=backend_env(backend), capture_output=True,
                             text=True, timeout=timeout_s)
        ok = res.returncode == 0 and "ok" in res.stdout
        lines = [ln.strip() for ln in res.stderr.splitlines() if ln.strip()]
        reason = "" if ok else (lines[-1] if lines else f"exit status {res.returncode}")
    except subprocess.TimeoutExpired:
        ok, reason = False, f"no answer within {timeout_s:g} s"
    _probe_cache[backend] = (ok, reason)
    return ok, reason


def no_backend_error(tried: dict[str, str]) -> RenderError:
    what = "; ".join(f"MUJOCO_GL={b}: {why}" for b, why in tried.items())
    return RenderError(f"no OpenGL backend can render off-screen (tried {what}); install Mesa's EGL/OSMesa, e.g. "
                       f"`apt-get install {GL_PACKAGES}`")



#: Set in the render child's environment: the parent's process id (the child stops when it is gone).
PARENT_ENV = "PAMTWIN_RENDER_PARENT"
#: Seconds the render child has to finalize after the parent passed it an interrupt, before it is killed.
CHILD_GRACE_S = 30.0


def run_child(job_json: str, backend: str) -> tuple[dict, int]:
    """Run the render job ``job_json`` in ``python -m pamtwin.render`` with ``MUJOCO_GL=backend``.

    Returns ``(report, signum)``: the child's report, ``{"result": ...}`` or
    ``{"kind": ..., "error": ...}`` (see :func:`pamtwin.render.jobs.child_main`;
    ``{}`` if the child wrote none), and the signal that interrupted this
    process (0 if none).  The child runs in its own session, so that a
    terminal's Ctrl-C reaches it once, through the parent: SIGINT or SIGTERM
    here is passed on to the child once, which finalizes what it writes and
    stops; a second signal waits for that (up to :data:`CHILD_GRACE_S`, then
    the child is killed).  The child is never left behind: it is killed if
    this function ends any other way, and it stops by itself if this process
    dies (:func:`watch_parent`).
    """
    fd, res_path = tempfile.mkstemp(prefix="pamtwin-render-", suffix=".json")
    os.close(fd)
    caught: list[int] = []
    proc: subprocess.Popen | None = None
    forwarded_at: float | None = None   # time.monotonic() when the child was told

    def forward() -> None:
        nonlocal forwarded_at
        if caught and proc is not None and forwarded_at is None and proc.poll() is None:
            forwarded_at = time.monotonic()
            proc.send_signal(caught[0])

    def handler(signum, frame):
        caught.append(signum)
        forward()
    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, handler)
        except ValueError:   # not the main thread: signals stay as they are
            pass
    try:
        env = backend_env(backend)
        env[CHILD_ENV] = "1"
        env[PARENT_ENV] = str(os.getpid())
        proc = subprocess.Popen([sys.executable, "-m", "pamtwin.render", job_json, res_path], env=env,
                                start_new_session=True)
        forward()                       # a signal that came while the child was starting
        while proc.poll() is None:
            try:
                # short waits, each against the grace period from the moment the child was told: a signal
                # handled during a wait must not cut that wait's own timeout to the child's deadline
                proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                if forwarded_at is not None and time.monotonic() - forwarded_at > CHILD_GRACE_S:
                    proc.kill()         # the child did not finalize in time
        try:
            report = json.loads(pathlib.Path(res_path).read_text() or "{}")
        except ValueError:
            report = {}
        if not report and proc.returncode is not None and proc.returncode < 0:
            report = {"kind": "error", "error": f"render child (MUJOCO_GL={backend}) ended by signal "
                                                f"{-proc.returncode} without a report"}
        return report, (caught[0] if caught else 0)
    finally:
        if proc is not None and proc.poll() is None:   # an error here: no child is left behind
            proc.kill()
            proc.wait()
        for s, h in old.items():
            signal.signal(s, h)
        try:
            os.unlink(res_path)
        except OSError:
            pass


def watch_parent() -> None:
    """In the render child: stop (SIGTERM, handled as an interrupt) when the parent process dies.

    Linux only (``prctl(PR_SET_PDEATHSIG)``); elsewhere the parent's own
    handlers are what stops the child.
    """
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)    # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:                    # the parent died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)
