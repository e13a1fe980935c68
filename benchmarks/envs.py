"""Episodes per second of GearDiagnosis-v0 with SWVD observations of a 0.5 s window.

Measures, in one run: the single env (simulating each episode), the native
vector env (all sub-environments simulated in one batched kernel call per
autoreset), each on the realistic task (the default: structure, manufacturing
errors and sensor path drawn per episode) and on the clean task
(``realism.nuisances = []``), and replay mode (episodes drawn from a built
dataset of 0.5 s windows with stored signals; observations computed once at
construction, that time reported separately). The realistic and the clean
env alternate in blocks and each reports its best block, so that the shared
machine's drifts hit both alike. The single env's look-ahead (a plain reset
simulates ``LOOKAHEAD`` episodes as one batch) is measured against one
episode per reset in the same way. Targets on a 2-core machine: 30, 150 and
5,000 episodes/s; a realistic episode at most 1.5 x a clean one.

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
from gear_env.envs import diagnosis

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


def vector_episodes_per_s(vec, episodes: int) -> float:
    vec.reset(seed=0)
    rounds = max(1, episodes // vec.num_envs)
    t0 = time.perf_counter()
    for _ in range(rounds):  # one step decides, the next (NEXT_STEP autoreset) starts new episodes
        vec.step(np.zeros(vec.num_envs, dtype=np.int64))
        vec.step(np.zeros(vec.num_envs, dtype=np.int64))
    return rounds * vec.num_envs / (time.perf_counter() - t0)


def interleaved(measure, envs: dict, episodes: int, repeats: int) -> dict:
    """Best rate of each env over ``repeats`` alternating blocks: the shared machine's drifts hit both alike."""
    best = dict.fromkeys(envs, 0.0)
    for _ in range(repeats):
        for name, env in envs.items():
            best[name] = max(best[name], measure(env, episodes // repeats))
    return best


def one_per_reset(env, episodes: int, repeats: int) -> tuple[float, float]:
    """The single env's best rate with ``LOOKAHEAD = 1`` (one episode simulated per reset) and with the
    default look-ahead, in alternating blocks; the default is restored."""
    default = diagnosis.LOOKAHEAD
    best = {1: 0.0, default: 0.0}
    try:
        for _ in range(repeats):
            for lookahead in best:
                diagnosis.LOOKAHEAD = lookahead
                best[lookahead] = max(best[lookahead], episodes_per_s(env, episodes // repeats))
    finally:
        diagnosis.LOOKAHEAD = default
    return best[1], best[default]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=320, help="episodes for each simulated env")
    parser.add_argument("--num-envs", type=int, default=32, help="sub-environments of the vector env")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    res: dict = {"cpu_count": os.cpu_count(), "num_envs": opts.num_envs}
    tasks = {"realistic": {}, "clean": {"realism": {"nuisances": []}}}
    singles = {t: gym.make("gear_env:GearDiagnosis-v0", observation="swvd", sampler=s) for t, s in tasks.items()}
    for env in singles.values():
        episodes_per_s(env, 8)  # compile (the realistic draws meet several kernel variants)
    for task, rate in interleaved(episodes_per_s, singles, opts.episodes, 4).items():
        res[f"{task}_single_episodes_per_s"] = rate
    res["lookahead_1_episodes_per_s"], res["lookahead_default_episodes_per_s"] = one_per_reset(
        singles["realistic"], opts.episodes, 4)
    vectors = {t: gym.make_vec("gear_env:GearDiagnosis-v0", num_envs=opts.num_envs,
                               vectorization_mode="vector_entry_point", observation="swvd", sampler=s)
               for t, s in tasks.items()}
    for vec in vectors.values():
        vector_episodes_per_s(vec, 2 * opts.num_envs)  # compile the batch kernels
    for task, rate in interleaved(vector_episodes_per_s, vectors, 2 * opts.episodes, 4).items():
        res[f"{task}_vector_episodes_per_s"] = rate

    with tempfile.TemporaryDirectory() as tmp:
        recipe = Path(tmp) / "replay.toml"
        recipe.write_text(REPLAY_RECIPE)
        build_dataset(recipe, Path(tmp) / "data", workers=1)
        t0 = time.perf_counter()
        replay = gym.make("gear_env:GearDiagnosis-v0", observation="swvd", dataset=str(Path(tmp) / "data"))
        res["replay_setup_s"] = time.perf_counter() - t0
        res["replay_episodes_per_s"] = episodes_per_s(replay, 20_000)

    print(f"{os.cpu_count()} CPUs; GearDiagnosis-v0, SWVD observation of a 0.5 s window\n")
    print("| Measurement | Realistic task | Clean task | Clean / realistic | Target |\n|---|---|---|---|---|")
    for kind, label, target in (("single", f"single env ({diagnosis.LOOKAHEAD} episodes per batch)", ">= 30"),
                                ("vector", f"native vector env ({opts.num_envs} sub-envs)", ">= 150")):
        real, clean = res[f"realistic_{kind}_episodes_per_s"], res[f"clean_{kind}_episodes_per_s"]
        print(f"| {label} | {real:.1f} episodes/s | {clean:.1f} episodes/s | {clean / real:.2f} | {target}; "
              "ratio <= 1.5 |")
    one, ahead = res["lookahead_1_episodes_per_s"], res["lookahead_default_episodes_per_s"]
    print(f"| single env, one episode per reset (`LOOKAHEAD = 1`), alternating with the default | {one:.1f} "
          f"episodes/s (the default {ahead:.1f}: {ahead / one:.2f} x) | | | |")
    print(f"| replay mode (128 stored realistic episodes; {res['replay_setup_s']:.1f} s to compute their "
          f"observations) | {res['replay_episodes_per_s']:.0f} episodes/s | | | >= 5,000 |")
    if opts.json:
        Path(opts.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
