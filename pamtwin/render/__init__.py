"""Off-screen rendering of the twin: scenarios and logs to MP4 or PNG."""
from pamtwin.render.core import (BACKENDS, GLUnavailable, RenderError, RenderJob, RenderResult, frame_times,
                                 parse_size, probe_backend, process_backend, render, render_log, render_scenario)

__all__ = ["BACKENDS", "GLUnavailable", "RenderError", "RenderJob", "RenderResult", "frame_times", "parse_size",
           "probe_backend", "process_backend", "render", "render_log", "render_scenario"]
