"""Off-screen rendering of the twin: videos (H.264 MP4) and stills (PNG) of twin runs and run logs.

Modules: :mod:`~pamtwin.render.jobs` (what to render, the job runner),
:mod:`~pamtwin.render.view` (the drawing), :mod:`~pamtwin.render.video`
(MP4 and PNG output), :mod:`~pamtwin.render.backend` (the GL backend and
the render child).

What is drawn
-------------
The MJCF scene (``models/testbed/testbed.xml``) from one of its named cameras
(``front``, ``side``, ``track``), with

- each muscle (its tendon) coloured from blue (0 bar gauge) through violet
  (half the supply pressure) to red (the supply pressure), and drawn
  wider as its pressure grows (0.7 to 1.8 times the model's tendon width);
- a translucent green ghost of the arm at the reference angle (drawn only
  where the reference differs from the angle; a log without a reference has
  ``angle_ref_rad == angle_rad``);
- the payload only while one is attached (``payload_kg > 0``);
- a caption: time, angle, reference, both pressures in bar gauge;
- with ``--compare A.mcap B.mcap``: log A drawn solid, log B as a
  translucent orange ghost arm, both at the same times, a caption line each.

Frame timing
------------
Frames are taken at the nominal times ``t_k = start + k / fps`` for every
``k >= 0`` with ``t_k < end``; so a run of duration ``D`` gives ``D * fps``
frames.  While a scenario runs (1 kHz control periods ``t_j = j dt``), frame
``k`` is the state of the first control instant with ``t_j >= t_k``
(``t_j = ceil(t_k / dt) dt``): the state at the moment the control-period
clock crosses the frame time, less than one control period (1 ms) after
``t_k``.  The caption prints ``t_j``.  The scenario runs through the one run
loop (:func:`pamtwin.run.loop.run_loop`); a sink of it takes the frames.  A
recorded log (twin or hardware) is re-rendered at exactly ``t_k``: angle,
reference and pressures are linearly interpolated between samples, the
payload is held from the last sample at or before ``t_k``.

GL backend
----------
Rendering is off-screen through ``mujoco.Renderer`` with ``MUJOCO_GL=egl``
(Mesa's software EGL without a GPU), with ``osmesa`` as fallback; the order
can be changed with ``PAMTWIN_RENDER_BACKENDS=osmesa,egl``.  MuJoCo binds
its GL backend when ``mujoco`` is first imported, and ``import pamtwin``
imports mujoco, so :func:`render` works like this: if this process was
started with ``MUJOCO_GL=egl`` (or ``osmesa``) it renders in process;
otherwise (or if that backend cannot create a context) it probes each
backend in a short subprocess and renders in a child process
(``python -m pamtwin.render``) started with the first backend that works.
If none works the error names the backends tried, why each failed and the
packages to install (``apt-get install libegl1 libgl1 libosmesa6``).  The
lower-level :class:`ArmView` renders in process only and raises
:class:`GLUnavailable` if this process's backend cannot render.

Cost
----
One ``Renderer`` and one frame buffer are reused for the whole video; the
floor reflection is switched off (a second scene pass, nearly invisible at
the floor's 5 % reflectance); shadows stay on.  Frames go to the bundled
ffmpeg of ``imageio-ffmpeg`` (libx264, yuv420p, ``-preset veryfast -crf
20``) through a pipe, so encoding runs in parallel with rendering.
"""
from pamtwin.render.backend import BACKENDS, GLUnavailable, RenderError, probe_backend, process_backend
from pamtwin.render.jobs import RenderJob, RenderResult, frame_times, parse_size, render, render_log, render_scenario

__all__ = ["BACKENDS", "GLUnavailable", "RenderError", "RenderJob", "RenderResult", "frame_times", "parse_size",
           "probe_backend", "process_backend", "render", "render_log", "render_scenario"]
