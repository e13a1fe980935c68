"""Episodes per second of GearDiagnosis-v0 with SWVD observations of a 0.5 s window.

Measures, in one run: the single env (simulating each episode), the native
vector env (all sub-environments simulated in one batched kernel call per
autoreset) and replay mode (episodes drawn from a built dataset of 0.5 s
windows with stored signals; observations computed once at construction,
that time reported separately). Targets on a 2-core machine: 30, 150 and
5,000 episodes/s.

Run:  python benchmarks/envs.py [--episodes N] [--num-envs N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import gear_env  # noqa: F401 - registers the envs
from gear_env.data import build_dataset

REPLAY_RECIPE = """name = "env-replay"
seed = 3
chunk_size = 32
store_signals = true
[sampler]
duration_s = 0.5
[sampler.solver]
method = "exact"
warmup_s = 0.05
[splits.train]
size = 128
[features.spectrum]
kind = "spectrum"
segment_length = 1024
"""


def episodes_per_s(env, episodes: int) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(episodes):
        env.reset()
        env.step(env.action_space.sample())
    return episodes / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=320, help="episodes for each simulated env")
    parser.add_argument("--num-envs", type=int, default=32, help="sub-environments of the vector env")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    res: dict = {"cpu_count": os.cpu_count()}
    single = gym.make("gear_env:GearDiagnosis-v0", observation="swvd")
    episodes_per_s(single, 2)  # compile
    res["single_episodes_per_s"] = episodes_per_s(single, opts.episodes)

    vec = gym.make_vec("gear_env:GearDiagnosis-v0", num_envs=opts.num_envs, vectorization_mode="vector_entry_point",
                       observation="swvd")
    vec.reset(seed=0)
    rounds = max(1, opts.episodes // opts.num_envs)
    t0 = time.perf_counter()
    for _ in range(rounds):  # one step decides, the next (NEXT_STEP autoreset) starts new episodes
        vec.step(np.zeros(opts.num_envs, dtype=np.int64))
        vec.step(np.zeros(opts.num_envs, dtype=np.int64))
    res["vector_episodes_per_s"] = rounds * opts.num_envs / (time.perf_counter() - t0)
    res["num_envs"] = opts.num_envs

    with tempfile.TemporaryDirectory() as tmp:
        recipe = Path(tmp) / "replay.toml"
        recipe.write_text(REPLAY_RECIPE)
        build_dataset(recipe, Path(tmp) / "data", workers=1)
        t0 = time.perf_counter()
        replay = gym.make("gear_env:GearDiagnosis-v0", observation="swvd", dataset=str(Path(tmp) / "data"))
        res["replay_setup_s"] = time.perf_counter() - t0
        res["replay_episodes_per_s"] = episodes_per_s(replay, 20_000)

    print(f"{os.cpu_count()} CPUs; GearDiagnosis-v0, SWVD observation of a 0.5 s window\n")
    print("| Measurement | Result | Target |\n|---|---|---|")
    print(f"| single env | {res['single_episodes_per_s']:.1f} episodes/s | >= 30 |")
    print(f"| native vector env ({opts.num_envs} sub-envs) | {res['vector_episodes_per_s']:.1f} episodes/s | >= 150 |")
    print(f"| replay mode (128 stored episodes; {res['replay_setup_s']:.1f} s to compute their observations) | "
          f"{res['replay_episodes_per_s']:.0f} episodes/s | >= 5,000 |")
    if opts.json:
        Path(opts.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
