"""The envs' Gymnasium registration, without importing them: ``gym.make`` imports an env when it makes one."""

from __future__ import annotations

__all__ = ["REWARD_THRESHOLD", "make_active_diagnosis", "make_diagnosis", "register_envs"]

REWARD_THRESHOLD = -0.25
"""Registered ``reward_threshold`` of both envs: a mean reward that halves the cost of the best blind answer
under the default costs and fault probability 0.5 (always "faulty": a false alarm, cost 1, half the time)."""


# gym.make's entry points are functions, not the classes: gym.make reads a class's metadata and, where it lacks
# "human" (a headless machine), hands render_mode="human" to Gymnasium's HumanRendering wrapper, which fails at
# reset for want of pygame. A function has no metadata, so the mode reaches the env, which refuses it when made,
# naming the missing display.
def make_diagnosis(**kwargs):
    """``GearDiagnosis-v0``'s entry point: ``GearDiagnosisEnv(**kwargs)``."""
    from gear_env.envs.diagnosis import GearDiagnosisEnv

    return GearDiagnosisEnv(**kwargs)


def make_active_diagnosis(**kwargs):
    """``GearActiveDiagnosis-v0``'s entry point: ``GearActiveDiagnosisEnv(**kwargs)``."""
    from gear_env.envs.active import GearActiveDiagnosisEnv

    return GearActiveDiagnosisEnv(**kwargs)


def register_envs() -> None:
    """Register the envs with Gymnasium (idempotent: a second call changes nothing).

    ``gym.make`` returns the env itself, unwrapped: each env ends its own episodes (one decision, or the
    active env's ``max_windows`` budget) and reports that limit as ``env.spec.max_episode_steps``; the ids
    register none, because ``gym.make`` would wrap every env in a ``TimeLimit`` of the registered one
    whatever its budget. Both register ``reward_threshold`` (``REWARD_THRESHOLD``). Each env refuses ``step``
    before ``reset`` and after the end, and passes both env checkers as ``gym.make`` returns it (the tests run
    them), so no ``TimeLimit``, order enforcing or passive checker wrapper is added.
    """
    import gymnasium as gym

    bare = dict(order_enforce=False, disable_env_checker=True, reward_threshold=REWARD_THRESHOLD)
    specs = {
        "GearDiagnosis-v0": dict(entry_point="gear_env.registration:make_diagnosis",
                                 vector_entry_point="gear_env.envs:GearDiagnosisVectorEnv", **bare),
        "GearActiveDiagnosis-v0": dict(entry_point="gear_env.registration:make_active_diagnosis", **bare),
    }
    for env_id, kwargs in specs.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **kwargs)
