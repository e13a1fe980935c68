"""Stable-Baselines3 agents on the gear_env environments: training and evaluation used by the
agent script and the benchmark."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from gear_env.learn.metrics import balanced_accuracy

__all__ = ["ALGOS", "LearningCurve", "episode_scores", "evaluate_agent", "make_agent", "play_episodes"]


ALGOS = ("ppo", "dqn", "recurrent_ppo")


def make_agent(env: gym.Env, algo: str = "ppo", seed: int = 0, tensorboard_log: str | None = None, **kwargs):
    """A PPO (default), DQN or recurrent PPO (sb3-contrib's ``RecurrentPPO``, an LSTM policy: memory of
    every window seen) agent with the policy the observation space calls for; ``kwargs`` go to the algorithm."""
    from stable_baselines3 import DQN, PPO

    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r} must be one of {list(ALGOS)}")
    space = env.observation_space
    kind = "MultiInput" if isinstance(space, gym.spaces.Dict) else "Cnn" if len(space.shape) == 3 else "Mlp"
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        cls, policy = RecurrentPPO, f"{kind}LstmPolicy"
    else:
        cls, policy = {"ppo": PPO, "dqn": DQN}[algo], f"{kind}Policy"
    defaults = {"learning_starts": 256, "buffer_size": 20_000} if algo == "dqn" else {"n_steps": 256, "batch_size": 64}
    return cls(policy, env, seed=seed, tensorboard_log=tensorboard_log, **(defaults | kwargs))


class LearningCurve(BaseCallback):
    """An SB3 callback's record of training: after every rollout, the timesteps so far and the mean reward
    of the last (up to 100) finished episodes (SB3's Monitor buffer)."""

    def __init__(self):
        super().__init__()
        self.points: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = self.model.ep_info_buffer
        if episodes:
            self.points.append((int(self.num_timesteps), float(np.mean([e["r"] for e in episodes]))))


def evaluate_agent(model, env: gym.Env, episodes: int | str, seed: int) -> dict[str, Any]:
    """``episode_scores`` of the episodes ``play_episodes`` plays."""
    return episode_scores(play_episodes(model, env, episodes, seed))


def episode_scores(played: dict[str, np.ndarray]) -> dict[str, Any]:
    """Accuracy and balanced accuracy of the final decisions, mean reward and mean windows used, of the
    episodes ``play_episodes`` played; an episode ended without a decision (-1) counts as wrong."""
    declared, truths = played["declared"], played["truth"]
    return {"episodes": int(truths.size), "accuracy": float(np.mean(declared == truths)),
            "balanced_accuracy": balanced_accuracy(declared, truths), "mean_reward": float(np.mean(played["reward"])),
            "mean_windows": float(np.mean(played["windows"]))}


def play_episodes(model, env: gym.Env, episodes: int | str, seed: int) -> dict[str, np.ndarray]:
    """Each episode's true class, declared class (-1: ended without a decision), total reward and windows used,
    the policy acting deterministically.

    ``episodes``: how many to draw (with ``seed``), or ``"all"``: in replay mode, every stored episode once,
    in order (``reset(options={"episode": i})``), the episodes a fixed rule is scored on. A recurrent policy
    gets its state back each step and a fresh one at each episode's start (other policies ignore both).
    """
    if episodes == "all":
        replay = env.unwrapped.diagnosis.replay
        if replay is None:
            raise ValueError("episodes = 'all' scores every stored episode: the env must replay a dataset "
                             "(make it with dataset=)")
        resets = [{"options": {"episode": i}} for i in range(len(replay))]
    elif isinstance(episodes, int) and not isinstance(episodes, bool) and episodes >= 1:
        resets = [{}] * episodes
    else:
        raise ValueError(f"episodes = {episodes!r} must be an int >= 1 or 'all'")
    truths, declared, rewards, windows = [], [], [], []
    for i, kwargs in enumerate(resets):
        obs, info = env.reset(seed=seed if i == 0 else None, **kwargs)
        total, done, state, start = 0.0, False, None, np.ones(1, dtype=bool)
        while not done:
            action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.zeros(1, dtype=bool)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        truths.append(info["true_class"])
        declared.append(info.get("declared", -1))
        rewards.append(total)
        windows.append(int(info.get("windows_used", 1)))
    return {"truth": np.array(truths), "declared": np.array(declared), "reward": np.array(rewards),
            "windows": np.array(windows)}
