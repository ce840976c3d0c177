"""Replay modes and the recording fields each needs: one table for the replay, the fit, their ``--help`` and docs.

No imports: the command line builds its help from it without loading numpy or MuJoCo.
"""
from __future__ import annotations

MODES = ("closed", "open", "pressure")
#: The fields each mode needs in the recording (besides ``t_s``); ``u*`` and ``angle_ref_rad`` in every sample.
#: ``tau_ext_nm``, ``velocity_rad_s`` and ``payload_kg`` are used where present.
NEEDS = {"closed": ("angle_rad", "angle_ref_rad", "p1_pa", "p2_pa"),
         "open": ("angle_rad", "p1_pa", "p2_pa", "u1_v", "u2_v"),
         "pressure": ("p1_pa", "p2_pa")}
COMPLETE_FIELDS = ("u1_v", "u2_v", "angle_ref_rad")
#: What the fields are, for the messages.
WORDS = {"angle_rad": "the angle", "angle_ref_rad": "the reference", "p1_pa": "the pressures", "p2_pa": "the pressures",
         "u1_v": "the valve voltages", "u2_v": "the valve voltages"}


def mode_help(modes=MODES) -> str:
    """One line per mode: what it does and the fields it needs (``--help`` and the docs)."""
    what = {"closed": "the recording's controller on its reference", "open": "the recorded valve voltages",
            "pressure": "the recorded pressures (valves bypassed), and tau_ext_nm if recorded"}
    return "; ".join(f"{m}: {what[m]}, needs {', '.join(NEEDS[m])}" for m in modes)


#: The replay modes a dynamic fit uses.
FIT_MODES = ("open", "pressure")
