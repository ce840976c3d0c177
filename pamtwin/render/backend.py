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
import subprocess
import sys
import tempfile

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



def run_child(job_json: str, backend: str) -> dict:
    """Run the render job ``job_json`` in ``python -m pamtwin.render`` with ``MUJOCO_GL=backend``; its report.

    The report is ``{"result": ...}`` or ``{"kind": ..., "error": ...}`` (see
    :func:`pamtwin.render.jobs.child_main`); ``{}`` if the child wrote none.
    """
    fd, res_path = tempfile.mkstemp(prefix="pamtwin-render-", suffix=".json")
    os.close(fd)
    try:
        env = backend_env(backend)
        env[CHILD_ENV] = "1"
        subprocess.run([sys.executable, "-m", "pamtwin.render", job_json, res_path], env=env, check=False)
        try:
            return json.loads(pathlib.Path(res_path).read_text() or "{}")
        except ValueError:
            return {}
    finally:
        try:
            os.unlink(res_path)
        except OSError:
            pass
