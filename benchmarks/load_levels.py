"""Does looking at other load levels give new evidence? Fixed-k rules on the same episodes of
``GearActiveDiagnosis-v0`` with ``loads = L``: k windows at the episode's own load against k windows spread over
its load levels (the same machine and fault under other loads).

A per-window classifier (the condition indicators, the package's ``train_classifier``) is trained on the
training machines of ``recipes/machines-quick.toml`` (built into ``--data`` if absent: 0.25 s windows at 20 kHz,
the env's windows); each episode's every window is scored once (``observation="posterior"``: its log-odds of a
fault, ``env.unwrapped.episode_looks``). Rules: faulty where the mean log-odds of the k windows exceeds a
threshold tuned on the first half of the episodes (``active_benchmark.tune_threshold``), scored on the second
half with a 95 % bootstrap interval; "same load" reads windows 1..k of level 0, "spread" window i of level
i mod L. Also the log-odds variance within a level and between the levels of an episode.

Run:  python benchmarks/load_levels.py [--episodes 200] [--loads 4] [--windows 8] [--data DIR] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import gear_env  # noqa: F401 - registers the envs
from gear_env.active_benchmark import decide_k, paired_difference, tune_threshold
from gear_env.data import build_dataset
from gear_env.learn import save_model, train_classifier
from gear_env.learn.metrics import balanced_accuracy, bootstrap_interval
from gear_env.progress import progress_bar


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--loads", type=int, default=4)
    parser.add_argument("--windows", type=int, default=8, help="windows per load level (the budget)")
    parser.add_argument("--data", default="results/baseline/data", help="the machines-quick dataset")
    parser.add_argument("--out", default="docs/baseline/load_levels.json")
    args = parser.parse_args()
    t0 = time.perf_counter()
    build_dataset("machines-quick", args.data)
    model, record = train_classifier(args.data, "indicators", epochs=30)
    folder = Path(args.data).parent / "indicators-classifier"
    save_model(model, folder, record)
    env = gym.make("GearActiveDiagnosis-v0", observation="posterior", classifier=str(folder), loads=args.loads,
                   max_windows=args.windows, sampler={"duration_s": 0.25})
    odds, truth = [], []
    with progress_bar("episodes", unit="episode") as progress:
        for e in range(args.episodes):
            _, info = env.reset(seed=e)
            odds.append(np.stack([lv[:, 0, 0] for lv in env.unwrapped.episode_looks]))  # (levels, windows)
            truth.append(info["true_class"])
            progress(e + 1, args.episodes)
    odds, truth = np.array(odds), np.array(truth)
    levels = np.arange(args.windows) % args.loads
    rounds = np.arange(args.windows) // args.loads
    same, spread = odds[:, 0, :], odds[:, levels, rounds]
    half = args.episodes // 2
    rows = {}
    base = None
    for k in range(1, args.windows + 1):
        for name, x in (("same load", same), ("spread over loads", spread)):
            t = tune_threshold(x[:half, :k].mean(axis=1), truth[:half])
            declared = decide_k(x[half:], k, t)
            if base is None:
                base = declared
            rows[f"{name}, k = {k}"] = {
                "balanced_accuracy": balanced_accuracy(declared, truth[half:]),
                "ci95": bootstrap_interval(declared, truth[half:]),
                "minus_k1": paired_difference(declared, truth[half:], base)}
    result = {"episodes": args.episodes, "loads": args.loads, "windows": args.windows, "rules": rows,
              "within_level_variance": float(np.mean(odds.var(axis=2))),
              "between_levels_variance": float(np.mean(odds.mean(axis=2).var(axis=1))),
              "between_episodes_variance": float(odds.mean(axis=(1, 2)).var()),
              "seconds": time.perf_counter() - t0}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    for name, row in rows.items():
        lo, hi = row["ci95"]
        d = row["minus_k1"]
        print(f"{name:24s} BA {row['balanced_accuracy']:.3f} [{lo:.3f}, {hi:.3f}]  minus k=1 {d['mean']:+.3f} "
              f"[{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]")
    print(f"log-odds variance: within a level {result['within_level_variance']:.3f}, between an episode's levels "
          f"{result['between_levels_variance']:.3f}, between episodes {result['between_episodes_variance']:.3f} "
          f"({result['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
