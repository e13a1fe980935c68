"""Gymnasium environments: ``GearDiagnosis-v0`` (one window, one decision, with a native vector env)
and ``GearActiveDiagnosis-v0`` (look again at a cost, or decide)."""

from gear_env.envs.active import DEFAULT_MAX_WINDOWS, GearActiveDiagnosisEnv
from gear_env.envs.diagnosis import GearDiagnosisEnv, GearDiagnosisVectorEnv
from gear_env.envs.observation import OBSERVATION_KINDS

__all__ = ["DEFAULT_MAX_WINDOWS", "OBSERVATION_KINDS", "GearActiveDiagnosisEnv", "GearDiagnosisEnv",
           "GearDiagnosisVectorEnv", "register_envs"]


def register_envs() -> None:
    """Register the envs with Gymnasium (idempotent: a second call changes nothing)."""
    import gymnasium as gym

    specs = {
        "GearDiagnosis-v0": dict(entry_point="gear_env.envs:GearDiagnosisEnv",
                                 vector_entry_point="gear_env.envs:GearDiagnosisVectorEnv", max_episode_steps=1),
        "GearActiveDiagnosis-v0": dict(entry_point="gear_env.envs:GearActiveDiagnosisEnv",
                                       max_episode_steps=DEFAULT_MAX_WINDOWS),
    }
    for env_id, kwargs in specs.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **kwargs)
