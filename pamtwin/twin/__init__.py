"""The twin: the MJCF model with the PAM physics injected through MuJoCo's callbacks."""
from pamtwin.twin.core import DEFAULT_MODEL, PAM_CLASS, PamPhysics, Twin, TwinState, pam_actuators, tube_volume_m3

__all__ = ["DEFAULT_MODEL", "PAM_CLASS", "PamPhysics", "Twin", "TwinState", "pam_actuators", "tube_volume_m3"]
