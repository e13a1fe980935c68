"""Gymnasium environments: ``GearDiagnosis-v0`` (one window, one decision, with a native vector env)
and ``GearActiveDiagnosis-v0`` (look again at a cost, or decide)."""

from gear_env.envs.active import DEFAULT_MAX_WINDOWS, GearActiveDiagnosisEnv
from gear_env.envs.diagnosis import GearDiagnosisEnv, GearDiagnosisVectorEnv
from gear_env.envs.observation import OBSERVATION_KINDS
from gear_env.registration import REWARD_THRESHOLD, make_active_diagnosis, make_diagnosis, register_envs

__all__ = ["DEFAULT_MAX_WINDOWS", "OBSERVATION_KINDS", "REWARD_THRESHOLD", "GearActiveDiagnosisEnv", "GearDiagnosisEnv",
           "GearDiagnosisVectorEnv", "make_active_diagnosis", "make_diagnosis", "register_envs"]
