"""Stable-Baselines3 agents on the gear_env environments: training and evaluation used by the
agent script and the benchmark."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["evaluate_agent", "make_agent"]


def make_agent(env: gym.Env, algo: str = "ppo", seed: int = 0, tensorboard_log: str | None = None):
    """A PPO (default) or DQN agent with the policy the observation space calls for."""
    from stable_baselines3 import DQN, PPO

    if algo not in ("ppo", "dqn"):
        raise ValueError(f"algo = {algo!r} must be 'ppo' or 'dqn'")
    space = env.observation_space
    policy = ("MultiInputPolicy" if isinstance(space, gym.spaces.Dict)
              else "CnnPolicy" if len(space.shape) == 3 else "MlpPolicy")
    if algo == "ppo":
        return PPO(policy, env, n_steps=256, batch_size=64, seed=seed, tensorboard_log=tensorboard_log)
    return DQN(policy, env, learning_starts=256, buffer_size=20_000, seed=seed, tensorboard_log=tensorboard_log)


def evaluate_agent(model, env: gym.Env, episodes: int, seed: int) -> dict[str, Any]:
    """Accuracy and balanced accuracy of the final decisions, mean reward and mean windows used.

    An episode truncated without a decision counts as wrong.
    """
    truths, declared, rewards, windows = [], [], [], []
    obs, info = env.reset(seed=seed)
    for _ in range(episodes):
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        truths.append(info["true_class"])
        declared.append(info.get("declared", -1))
        rewards.append(total)
        windows.append(int(info.get("windows_used", 1)))
        obs, info = env.reset()
    truths, declared = np.array(truths), np.array(declared)
    recalls = [float(np.mean(declared[truths == c] == c)) for c in np.unique(truths)]
    return {"episodes": episodes, "accuracy": float(np.mean(declared == truths)),
            "balanced_accuracy": float(np.mean(recalls)), "mean_reward": float(np.mean(rewards)),
            "mean_windows": float(np.mean(windows))}
