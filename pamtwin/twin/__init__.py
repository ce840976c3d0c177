"""The twin: the MJCF model with the PAM physics injected through MuJoCo's callbacks."""
from pamtwin.physics.line import tube_volume_m3
from pamtwin.twin.core import DEFAULT_MODEL, Twin, TwinState
from pamtwin.twin.kernels import PamPhysics
from pamtwin.twin.model import PAM_CLASS, pam_actuators

__all__ = ["DEFAULT_MODEL", "PAM_CLASS", "PamPhysics", "Twin", "TwinState", "pam_actuators", "tube_volume_m3"]
