"""The environment's Gymnasium id, registered on ``import pamtwin.envs``."""
from __future__ import annotations

#: ``gymnasium.make(ENV_ID, scenario=..., action=...)``
ENV_ID = "pamtwin/PamArm-v0"
ENTRY_POINT = "pamtwin.envs.env:PamArmEnv"


def register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium (once; later calls change nothing).

    Also the target of the package's ``gymnasium.envs`` entry point (``pyproject.toml``), for
    loaders that read that plug-in group.  No time limit wrapper: an episode ends at its
    scenario's duration by itself (truncation).
    """
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)
