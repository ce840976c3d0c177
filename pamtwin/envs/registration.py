"""The environment's Gymnasium id, registered on ``import pamtwin.envs``."""
from __future__ import annotations

#: ``gymnasium.make(ENV_ID, scenario=..., action=...)``
ENV_ID = "pamtwin/PamArm-v0"
ENTRY_POINT = "pamtwin.envs.env:PamArmEnv"
#: ``gymnasium.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point")``: one batch of N twins
VECTOR_ENTRY_POINT = "pamtwin.envs.vector:PamArmVectorEnv"
#: ``gymnasium.make(DELTA_ENV_ID)``: the Delta's ``delta-pick-place`` (any robot's scenario with ``scenario=``)
DELTA_ENV_ID = "pamtwin/PamDelta-v0"
ROBOT_ENTRY_POINT = "pamtwin.envs.robot_env:PamRobotEnv"


def register_envs() -> None:
    """Register :data:`ENV_ID` and :data:`DELTA_ENV_ID` with Gymnasium (once; later calls change nothing).

    Also the target of the package's ``gymnasium.envs`` entry point (``pyproject.toml``), for
    loaders that read that plug-in group.  ``gymnasium.make_vec`` with
    ``vectorization_mode="vector_entry_point"`` makes :class:`pamtwin.envs.vector.PamArmVectorEnv`.  No time limit wrapper: an episode ends at its
    scenario's duration by itself (truncation).
    """
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)
    if DELTA_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=DELTA_ENV_ID, entry_point=ROBOT_ENTRY_POINT, kwargs={"scenario": "delta-pick-place"})
