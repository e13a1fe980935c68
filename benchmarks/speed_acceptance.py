"""Is the speed estimate good enough for diagnosis? Order-domain models given the estimated speed against the same
models given the true one, on the same windows.

For each window of each split of a built dataset (it must store the signals), the pinion speed is estimated from
the vibration of every stored channel (``estimate_speed``, fused), within the split's speed range widened by
10 % (what a user knows of the machine: its operating range, not the window's speed), and each order-domain
feature is recomputed from the estimate's pulses; the benchmark's saved model of that feature scores both. The
figure is the balanced accuracy with the estimated speed minus with the true one, on the windows the estimate
did not refuse, with a paired window-bootstrap 95 % interval; refused windows are counted.

Run (after ``gear-env benchmark --out results/benchmark``, whose dataset and models it reads):

    python benchmarks/speed_acceptance.py --benchmark results/benchmark
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gear_env.data import open_split
from gear_env.data.recipe import ANGLE_KINDS, parse_recipe
from gear_env.features import featurize
from gear_env.features.speed import estimate_speed
from gear_env.learn import load_model, prepare
from gear_env.learn.metrics import classification_metrics


def balanced_accuracy(p: np.ndarray, y: np.ndarray) -> float:
    return float(classification_metrics(np.stack([1 - p, p], axis=1), y, ["healthy", "faulty"])["balanced_accuracy"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--benchmark", default="results/benchmark", help="a gear-env benchmark's output folder")
    parser.add_argument("--splits", default="validation,test,snr")
    parser.add_argument("--seed", type=int, default=0, help="the models' seed")
    parser.add_argument("--bootstrap", type=int, default=1000)
    args = parser.parse_args()
    data = f"{args.benchmark}/data"
    first = open_split(data, "train")
    recipe = parse_recipe(first.store.manifest["recipe_text"])
    fs = float(first.store.manifest["sample_rate_Hz"])
    kinds = [name for name, spec in first.store.manifest["features"].items() if spec["params"]["kind"] in ANGLE_KINDS]
    models = {k: load_model(f"{args.benchmark}/models/{k}/seed{args.seed}")[0] for k in kinds}
    rng = np.random.default_rng(0)
    rows = {}
    t0 = time.perf_counter()
    for split in args.splits.split(","):
        s = open_split(data, split)
        y = s.labels()["faulty"].astype(np.int64)
        tachos = [s.tacho(i) for i in range(len(s))]
        rpm = np.concatenate([60.0 / np.diff(t) for t in tachos])
        speed_range = (0.9 * rpm.min(), 1.1 * rpm.max())
        teeth = s.scenario(0).transmission.gearbox.pinion_teeth
        signals = s.signals[:]
        estimated, refused = [], []
        for i in range(len(s)):
            try:
                est = estimate_speed(signals[i].astype(np.float64), fs, mesh_order=teeth, speed_range_rpm=speed_range)
                estimated.append(est.tacho_times_s())
            except ValueError:
                estimated.append(None)
                refused.append(i)
        keep = np.array([e is not None for e in estimated])
        row = {"windows": len(s), "refused": len(refused), "speed_range_rpm": list(speed_range), "features": {}}
        for k in kinds:
            scale = s.store.manifest["features"][k]["params"].get("scale", "linear")
            true_p = models[k].predict_proba(prepare(s.feature(k)[:], scale))[:, 1]
            values = featurize({k: recipe.features[k]}, signals[keep], fs,
                               [e for e in estimated if e is not None])[k].values
            est_p = models[k].predict_proba(prepare(values, scale))[:, 1]
            a, b, yk = true_p[keep], est_p, y[keep]
            diffs = []
            for _ in range(args.bootstrap):
                j = rng.integers(0, yk.size, yk.size)
                if yk[j].min() != yk[j].max():
                    diffs.append(balanced_accuracy(b[j], yk[j]) - balanced_accuracy(a[j], yk[j]))
            true_ba, est_ba = balanced_accuracy(a, yk), balanced_accuracy(b, yk)
            row["features"][k] = {"true_speed": true_ba, "estimated_speed": est_ba, "difference": est_ba - true_ba,
                                  "difference_95": [float(np.percentile(diffs, q)) for q in (2.5, 97.5)]}
        rows[split] = row
    print("| split | feature | BA, true speed | BA, estimated | difference [95 %] | refused |")
    print("|---|---|---|---|---|---|")
    for split, row in rows.items():
        for k, r in row["features"].items():
            lo, hi = r["difference_95"]
            print(f"| {split} | {k} | {r['true_speed']:.3f} | {r['estimated_speed']:.3f} | {r['difference']:+.3f} "
                  f"[{lo:+.3f}, {hi:+.3f}] | {row['refused']}/{row['windows']} |")
    print(f"{time.perf_counter() - t0:.0f} s")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
