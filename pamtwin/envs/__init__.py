"""The twin as a Gymnasium environment, for learning-based and data-driven controllers.

``import pamtwin.envs`` registers ``pamtwin/PamArm-v0`` (the testbed) and ``pamtwin/PamDelta-v0`` (the Delta,
or any other robot's scenario: :mod:`~pamtwin.envs.robot_env`)::

    import gymnasium, pamtwin.envs
    env = gymnasium.make("pamtwin/PamArm-v0", scenario="square-4bar", action="pressure")

(or ``gymnasium.make("pamtwin.envs:pamtwin/PamArm-v0", ...)``, which imports
the package first).  Modules: :mod:`~pamtwin.envs.env` (the environment: its
observation, action, termination), :mod:`~pamtwin.envs.driver` (the action
modes, a driver of the one loop), :mod:`~pamtwin.envs.reward`,
:mod:`~pamtwin.envs.randomization` (domain randomization from a sweep-style
spec), :mod:`~pamtwin.envs.vector` (N environments as one batch, ``gymnasium.make_vec``),
:mod:`~pamtwin.envs.registration`.  See ``docs/gym.md``.
"""
from pamtwin.envs.env import EnvSettings, PamArmEnv
from pamtwin.envs.registration import ENV_ID, register_envs
from pamtwin.envs.reward import Reward

__all__ = ["ENV_ID", "EnvSettings", "PamArmEnv", "Reward", "register_envs"]

register_envs()
