"""Shortcut audit: what a model trained on the clean task learns that a real gearbox does not offer.

One dataset (0.25 s windows, y1 at 20 kHz, every load family, half the samples faulty), its splits drawn
from one recipe built here:

(a) models trained on the clean task (``realism.nuisances = []``) tested on the clean and on the realistic
    task;
(b) models trained on the realistic task tested on gear stages whose structure lies outside the training
    ranges (heavier, softer: masses and inertias x [1.4, 2], bearings and shafts x [0.25, 0.5], mesh
    stiffness x [0.5, 0.75]), and on another geometry: a stage from design data with 24/48 teeth of
    module 2.5 mm (the paper's pitch radii, so the same shaft speeds and a mesh 1.2 x faster), ISO 6336
    stiffness and disc inertias, randomized by the realistic preset around it;
(c) the clean-trained models on each nuisance alone: how far each one moves their false alarms.

Features: the spectrum and the SWVD map of the recipes, the same classifier as the feature benchmark
(``gear_env.learn.train_classifier``, 15 epochs), seeds 0-2; balanced accuracy and the false-alarm rate
(healthy windows called faulty), mean over the seeds.

Run:  python benchmarks/audit.py [--out results/audit] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from gear_env.data import build_dataset
from gear_env.learn import train_classifier
from gear_env.learn.train import load_split, predict
from gear_env.realism import NUISANCES

CLEAN = "{ realism = { nuisances = [] } }"
OUTSIDE = ("{ realism = { mass_scale = [1.4, 2.0], inertia_scale = [1.4, 2.0], bearing_stiffness_scale = "
           "[0.25, 0.5], shaft_stiffness_scale = [0.25, 0.5], mesh_stiffness_scale = [0.5, 0.75] } }")
GEOMETRY = "{ rig = { gear = { module_m = 0.0025, pinion_teeth = 24, wheel_teeth = 48 } } }"


def recipe_text() -> str:
    splits = [("train_clean", 384, CLEAN), ("validation_clean", 128, CLEAN), ("test_clean", 256, CLEAN),
              ("test_realistic", 256, None), ("train_realistic", 384, None), ("validation_realistic", 128, None),
              ("test_outside", 256, OUTSIDE), ("test_geometry", 256, GEOMETRY)]
    splits += [(f"only_{n}", 128, f'{{ realism = {{ nuisances = ["{n}"] }} }}') for n in NUISANCES]
    lines = ['name = "audit"', "seed = 11", "chunk_size = 32", "[sampler]", "duration_s = 0.25",
             "fault_probability = 0.5", "[sampler.solver]", 'method = "exact"', "warmup_s = 0.05"]
    for name, size, sampler in splits:
        lines += [f"[splits.{name}]", f"size = {size}"] + ([f"sampler = {sampler}"] if sampler else [])
    lines += ["[features.spectrum]", 'kind = "spectrum"', "segment_length = 1024", "band_Hz = [0.0, 8000.0]",
              "[features.swvd]", 'kind = "swvd"', "n_freqs = 256", "hop = 64", "band_Hz = [0.0, 8000.0]"]
    return "\n".join(lines) + "\n"


def scores(model, data: Path, split: str, feature: str) -> dict:
    x, y, _, _ = load_split(data, split, feature)
    p = predict(model, x)[:, 1]
    call = p >= 0.5
    healthy, faulty = y == 0, y == 1
    return {"balanced_accuracy": float(0.5 * (np.mean(~call[healthy]) + np.mean(call[faulty]))),
            "false_alarm_rate": float(np.mean(call[healthy]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/audit", help="output folder (dataset and results.json)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    opts = parser.parse_args()
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "audit.toml").write_text(recipe_text())
    t0 = time.perf_counter()
    build_dataset(out / "audit.toml", out / "data")
    print(f"dataset built in {time.perf_counter() - t0:.0f} s")
    tests = {"clean": ["validation_clean", "test_clean", "test_realistic"] + [f"only_{n}" for n in NUISANCES],
             "realistic": ["validation_realistic", "test_outside", "test_geometry"]}
    result: dict = {}
    for trained, splits in tests.items():
        for feature in ("spectrum", "swvd"):
            per = {s: [] for s in splits}
            for seed in opts.seeds:
                model, _ = train_classifier(out / "data", feature, seed=seed, epochs=15, train_split=f"train_{trained}")
                for s in splits:
                    per[s].append(scores(model, out / "data", s, feature))
            result[f"{trained}/{feature}"] = {s: {k: float(np.mean([r[k] for r in rs])) for k in rs[0]}
                                               for s, rs in per.items()}
            print(f"trained on the {trained} task, {feature}: done")
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")

    def row(key: str, split: str) -> str:
        r = result[key][split]
        return f"{r['balanced_accuracy']:.3f} / {r['false_alarm_rate']:.3f}"

    print(f"\nBalanced accuracy / false-alarm rate, mean over seeds {opts.seeds}\n")
    print("(a) trained on the clean task\n\n| test set | spectrum | SWVD |\n|---|---|---|")
    for split, label in (("test_clean", "clean"), ("test_realistic", "realistic")):
        print(f"| {label} | {row('clean/spectrum', split)} | {row('clean/swvd', split)} |")
    print("\n(b) trained on the realistic task\n\n| test set | spectrum | SWVD |\n|---|---|---|")
    for split, label in (("validation_realistic", "realistic, training ranges"),
                         ("test_outside", "structure outside the training ranges"),
                         ("test_geometry", "another geometry: 24/48 teeth, module 2.5 mm")):
        print(f"| {label} | {row('realistic/spectrum', split)} | {row('realistic/swvd', split)} |")
    print("\n(c) trained on the clean task, one nuisance on\n\n| nuisance | spectrum | SWVD |\n|---|---|---|")
    print(f"| none | {row('clean/spectrum', 'test_clean')} | {row('clean/swvd', 'test_clean')} |")
    for n in NUISANCES:
        print(f"| {n} | {row('clean/spectrum', f'only_{n}')} | {row('clean/swvd', f'only_{n}')} |")


if __name__ == "__main__":
    main()
