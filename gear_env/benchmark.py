"""The feature benchmark: which features let a classifier tell faulty from healthy on unseen loads?

Builds (or reuses) an out-of-distribution dataset (``ood-quick`` for the quick preset,
``ood-load`` for ``full``), trains the same-capacity classifier (``FeatureClassifier``) on
every stored feature over several seeds, and reports balanced accuracy in distribution
(the validation split: the training loads) and out of distribution (the test split: load
families and frequencies never seen in training), with 95 % intervals over the seeds
(Student t). Writes ``results.json``, ``results.md`` and figures into the output folder.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data import build_dataset, load_recipe, open_split
from gear_env.data.recipe import RECIPES
from gear_env.learn import train_classifier
from gear_env.learn.train import load_split, predict
from gear_env.progress import progress_bar

__all__ = ["PRESETS", "run_benchmark"]

PRESETS = {
    "quick": {"recipe": "ood-quick.toml", "seeds": (0, 1, 2), "epochs": 15,
              "agent_steps": 4096, "agent_episodes": 128, "active_steps": 1024, "active_episodes": 64},
    "full": {"recipe": "ood-load.toml", "seeds": (0, 1, 2), "epochs": 20,
             "agent_steps": 8192, "agent_episodes": 256, "active_steps": 2048, "active_episodes": 128},
}
ACTIVE_WINDOW_S, ACTIVE_MAX_WINDOWS = 0.1, 3
T975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 8: 2.365, 10: 2.262}


def _interval(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t interval over the seeds."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()), float("nan")
    t = T975.get(v.size, 1.96)
    return float(v.mean()), float(t * v.std(ddof=1) / math.sqrt(v.size))


def run_benchmark(out: str | Path, preset: str = "quick", *, recipe: str | Path | None = None,
                  workers: int | None = None, settings: dict | None = None, log=print) -> dict[str, Any]:
    """Run a preset and write the results; ``recipe`` and ``settings`` (keys of ``PRESETS``) replace parts of it."""
    if preset not in PRESETS:
        raise ValueError(f"preset = {preset!r} must be one of {list(PRESETS)}")
    unknown = set(settings or {}) - set(PRESETS[preset])
    if unknown:
        raise ValueError(f"settings: unknown keys {sorted(unknown)}; allowed: {sorted(PRESETS[preset])}")
    cfg = PRESETS[preset] | (settings or {})
    recipe = Path(recipe) if recipe else RECIPES / cfg["recipe"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = out / "data"
    log(f"[1/3] dataset: {recipe.name} into {data}")
    with progress_bar(recipe.stem) as progress:
        store = build_dataset(recipe, data, workers=workers, progress=progress)
    build_s = time.perf_counter() - t0
    features = list(store.manifest["features"])
    rows, records, first_models = {}, {}, {}
    log(f"[2/3] classifiers: {len(features)} features x {len(cfg['seeds'])} seeds, {cfg['epochs']} epochs each "
        f"(dataset {build_s:.0f} s)")
    t1 = time.perf_counter()
    for feature in features:
        per_seed = []
        for seed in cfg["seeds"]:
            model, rec = train_classifier(data, feature, seed=seed, epochs=cfg["epochs"],
                                          eval_splits=("validation", "test"))
            per_seed.append(rec)
            first_models.setdefault(feature, model)  # the first seed's model shows the hardest cases
            log(f"{feature:10s} seed {seed}: in {rec['metrics']['validation']['balanced_accuracy']:.3f}, "
                f"out {rec['metrics']['test']['balanced_accuracy']:.3f}")
        records[feature] = per_seed
        ind = _interval([r["metrics"]["validation"]["balanced_accuracy"] for r in per_seed])
        ood = _interval([r["metrics"]["test"]["balanced_accuracy"] for r in per_seed])
        rows[feature] = {"in_distribution": ind, "out_of_distribution": ood,
                         "parameters": per_seed[0]["parameters"],
                         "train_samples_per_s": float(np.mean([r["train_samples_per_s"] for r in per_seed]))}
    train_s = time.perf_counter() - t1
    log(f"[3/3] agents: PPO on both envs x {len(cfg['seeds'])} seeds (classifiers {train_s:.0f} s)")
    t2 = time.perf_counter()
    agents = _agents(load_recipe(recipe), data, cfg, log)
    agents_s = time.perf_counter() - t2
    result = {"preset": preset, "recipe": str(recipe), "seeds": list(cfg["seeds"]), "epochs": cfg["epochs"],
              "splits": store.manifest["splits"], "build_s": build_s, "train_s": train_s, "agents_s": agents_s,
              "features": rows, "agents": agents,
              "runs": {f: [{k: r[k] for k in ("config", "metrics", "parameters")} for r in rs]
                       for f, rs in records.items()}}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    _figures(result, first_models, data, out)
    return result


def _agents(recipe, data: Path, cfg: dict, log) -> dict[str, Any]:
    """SB3 PPO agents, per seed: on GearDiagnosis-v0 replayed from the dataset (one window, spectrum), and on
    GearActiveDiagnosis-v0 simulated from each split's sampler (windows of 0.1 s, up to 3, spectrum)."""
    import gymnasium as gym

    from gear_env.learn.rl import evaluate_agent, make_agent

    def one_shot(split: str) -> gym.Env:
        return gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(data), split=split)

    def active(split: str) -> gym.Env:
        sampler = replace(recipe.splits[split].sampler, duration_s=ACTIVE_WINDOW_S)
        return gym.make("gear_env:GearActiveDiagnosis-v0", observation="spectrum", sampler=sampler,
                        max_windows=ACTIVE_MAX_WINDOWS)

    out = {}
    for name, make, steps, episodes in (
            ("PPO, GearDiagnosis-v0 (spectrum, replay)", one_shot, cfg["agent_steps"], cfg["agent_episodes"]),
            (f"PPO, GearActiveDiagnosis-v0 (spectrum, {ACTIVE_WINDOW_S} s windows, up to {ACTIVE_MAX_WINDOWS})",
             active, cfg["active_steps"], cfg["active_episodes"])):
        runs = []
        for seed in cfg["seeds"]:
            model = make_agent(make("train"), "ppo", seed)
            model.learn(total_timesteps=steps)
            runs.append({split: evaluate_agent(model, make(split), episodes, seed + 1)
                         for split in ("validation", "test")})
            log(f"{name} seed {seed}: in {runs[-1]['validation']['balanced_accuracy']:.3f}, "
                f"out {runs[-1]['test']['balanced_accuracy']:.3f}, windows {runs[-1]['test']['mean_windows']:.2f}")
        out[name] = {
            "in_distribution": _interval([r["validation"]["balanced_accuracy"] for r in runs]),
            "out_of_distribution": _interval([r["test"]["balanced_accuracy"] for r in runs]),
            "mean_windows": _interval([r["test"]["mean_windows"] for r in runs]),
            "timesteps": steps, "episodes": episodes, "runs": runs,
        }
    return out


def markdown(result: dict[str, Any]) -> str:
    lines = [f"Balanced accuracy, mean and 95 % interval over seeds {result['seeds']} "
             f"({result['epochs']} epochs; splits {result['splits']}):", "",
             "| feature | in distribution (validation) | out of distribution (test: unseen loads) | parameters |",
             "|---|---|---|---|"]
    for feature, row in result["features"].items():
        (mi, hi), (mo, ho) = row["in_distribution"], row["out_of_distribution"]
        lines.append(f"| {feature} | {mi:.3f} +- {hi:.3f} | {mo:.3f} +- {ho:.3f} | {row['parameters']:,} |")
    lines += ["", "SB3 agents (balanced accuracy of their decisions; windows: measurement cost, test split):", "",
              "| agent | in distribution | out of distribution | windows used |", "|---|---|---|---|"]
    for name, row in result.get("agents", {}).items():
        (mi, hi), (mo, ho), (mw, hw) = row["in_distribution"], row["out_of_distribution"], row["mean_windows"]
        lines.append(f"| {name} | {mi:.3f} +- {hi:.3f} | {mo:.3f} +- {ho:.3f} | {mw:.2f} +- {hw:.2f} |")
    return "\n".join(lines) + "\n"


def _figures(result: dict[str, Any], models: dict, data: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    feats = list(result["features"])
    x = np.arange(len(feats))
    fig, ax = plt.subplots(figsize=(8, 4))
    for shift, key, label in ((-0.18, "in_distribution", "in distribution"),
                              (0.18, "out_of_distribution", "unseen loads")):
        means = [result["features"][f][key][0] for f in feats]
        errs = [result["features"][f][key][1] for f in feats]
        ax.bar(x + shift, means, 0.36, yerr=errs, capsize=4, label=label)
    ax.axhline(0.5, color="0.5", ls=":", lw=1)
    ax.set(xticks=x, xticklabels=feats, ylim=(0, 1), ylabel="balanced accuracy",
           title="Healthy vs faulty, 95 % intervals over seeds")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(feats), figsize=(3 * len(feats), 3))
    for ax, f in zip(np.atleast_1d(axes), feats, strict=True):
        cm = np.array(result["runs"][f][0]["metrics"]["test"]["confusion_matrix"])
        ax.imshow(cm, cmap="Blues")
        for (i, j), v in np.ndenumerate(cm):
            ax.text(j, i, str(v), ha="center", va="center")
        names = ["healthy", "faulty"]
        ax.set(title=f"{f} (seed {result['seeds'][0]}, test)", xticks=[0, 1], yticks=[0, 1], xticklabels=names,
               yticklabels=names, xlabel="declared", ylabel="true")
    fig.tight_layout()
    fig.savefig(out / "confusion.png", dpi=110)
    plt.close(fig)

    # The hardest test cases for the time-frequency maps: misclassified with the highest confidence.
    maps = [f for f in feats if len(result["runs"][f][0]["config"]["input_shape"]) == 3]
    if not maps:
        return
    split = open_split(data, "test")
    fig, axes = plt.subplots(len(maps), 3, figsize=(10, 3 * len(maps)), squeeze=False)
    for row, f in zip(axes, maps, strict=True):
        xt, yt, _, _ = load_split(data, "test", f)
        p = predict(models[f], xt)
        wrong = np.flatnonzero(p.argmax(1) != yt)
        hardest = wrong[np.argsort(-p[wrong].max(1))][:3] if wrong.size else np.arange(min(3, len(yt)))
        axes_info = split.axes(f)
        for ax, i in zip(row, hardest, strict=False):
            v = split.feature(f)[int(i)][0]
            img = 10 * np.log10(np.maximum(np.abs(v), 1e-6 * np.abs(v).max())) if f == "swvd" else v
            t, fr = axes_info["time_s"], axes_info["frequency_Hz"]
            ax.imshow(img, origin="lower", aspect="auto", extent=(t[0], t[-1], fr[0], fr[-1]))
            sc = split.scenario(int(i)).labels
            ax.set_title(f"{f}: {sc['fault_type']}, {sc['load_family']} load, p={p[i].max():.2f}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "hardest.png", dpi=100)
    plt.close(fig)
