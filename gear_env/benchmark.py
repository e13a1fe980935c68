"""The feature benchmark on the realistic task: which features tell faulty from healthy where training never looked?

Builds (or reuses) the preset's dataset (``ood-quick`` for the quick preset, ``ood-load`` for
``full``): train and validation splits on some load families and frequencies, and held-out test sets
(``TEST_SETS``), each outside the training distribution in one respect. It trains the same-capacity
classifier (``FeatureClassifier``) on every stored feature over the seeds, saves every model
(``models/<feature>/seed<k>``: ``agents/evaluate.py`` and ``gear-env diagnose`` read them), and reports,
per test set and feature, as the mean and 95 % Student-t interval over the seeds:

- ``balanced_accuracy``: the mean of the healthy and the faulty recall, deciding faulty where
  p(faulty) > 0.5 (the argmax);
- ``auc``: the area under the ROC curve of p(faulty), how well the model ranks faulty above healthy
  whatever the threshold;
- ``false_alarm_rate``: the share of healthy samples declared faulty.

The detection rate of the local faults (crack, spall, breakage) against their severity is read on the
validation and severity splits together, whose loads, gearboxes and noise are the training ones. An SB3
PPO agent on ``GearDiagnosis-v0`` (``_agents``) gives the RL baseline; the agent that chooses how many
windows to look at has its own benchmark (``gear_env.active_benchmark``). Writes ``results.json``,
``results.md`` and figures into the output folder.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data import build_dataset, load_recipe, open_split
from gear_env.data.build import estimate_build
from gear_env.data.recipe import RECIPES
from gear_env.learn import classification_metrics, save_model, train_classifier
from gear_env.learn.train import load_split, predict
from gear_env.progress import progress_bar

__all__ = ["PRESETS", "TEST_SETS", "run_benchmark", "scored_sets"]

PRESETS = {
    "smoke": {"recipe": "ood-smoke.toml", "seeds": (0,), "epochs": 10, "agent_seeds": (0,), "agent_steps": 1024},
    "quick": {"recipe": "ood-quick.toml", "seeds": (0, 1, 2, 3, 4), "epochs": 15, "agent_seeds": (0, 1, 2),
              "agent_steps": 4096},
    "full": {"recipe": "ood-load.toml", "seeds": (0, 1, 2, 3, 4), "epochs": 20, "agent_seeds": (0, 1, 2),
             "agent_steps": 8192},
}
TEST_SETS = {
    "in distribution": ("validation",),
    "unseen loads": ("test",),
    "unseen gearboxes": ("gearboxes",),
    "severity 0.05-0.3": ("severity",),
    "SNR 0-10 dB": ("snr",),
    "confound": ("confound_load", "confound_fault"),
}
"""Each scored set and the splits it joins; a recipe's sets are those whose splits it has (validation needed)."""
METRICS = ("balanced_accuracy", "auc", "false_alarm_rate")
TRIVIAL = ("a constant answer (always healthy, or always faulty) scores balanced accuracy 0.500 and AUC 0.500 on "
           "every set; always healthy has a false-alarm rate of 0, always faulty 1")
"""What answering without looking scores, printed beside the results."""
SEVERITY_SPLITS = ("validation", "severity")
SEVERITY_EDGES = (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
LOCAL_FAULTS = ("crack", "spall", "breakage")
T975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}


def _interval(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t interval over the seeds (NaN half-width for one seed)."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()), float("nan")
    t = T975.get(v.size, 1.96)
    return float(v.mean()), float(t * v.std(ddof=1) / math.sqrt(v.size))


def _summary(values: list[float | None]) -> dict[str, Any]:
    """``{"mean", "ci95": [low, high], "per_seed"}`` of one metric over the seeds; None where a seed's value is
    undefined (an AUC without both classes, a severity bin without samples), so the JSON stays strict."""
    if any(v is None for v in values):
        return {"mean": None, "ci95": [None, None], "per_seed": values}
    mean, half = _interval(values)
    return {"mean": mean, "ci95": [None, None] if math.isnan(half) else [mean - half, mean + half],
            "per_seed": values}


def _cell(m: dict[str, Any]) -> str:
    """A summary as ``mean +- half-width`` (``n/a`` where undefined)."""
    if m["mean"] is None:
        return "n/a"
    return f"{m['mean']:.3f}" + ("" if m["ci95"][0] is None else f" +- {m['mean'] - m['ci95'][0]:.3f}")


def preset_config(presets: dict[str, dict], preset: str, settings: dict | None) -> dict[str, Any]:
    """A benchmark preset's settings with ``settings`` (some of its keys) replacing their values."""
    if preset not in presets:
        raise ValueError(f"preset = {preset!r} must be one of {list(presets)}")
    unknown = set(settings or {}) - set(presets[preset])
    if unknown:
        raise ValueError(f"settings: unknown keys {sorted(unknown)}; allowed: {sorted(presets[preset])}")
    return presets[preset] | (settings or {})


def scored_sets(splits: dict[str, int]) -> dict[str, tuple[str, ...]]:
    """The sets of ``TEST_SETS`` a dataset with these splits can score."""
    if "train" not in splits or "validation" not in splits:
        raise ValueError(f"the benchmark's recipe needs splits 'train' and 'validation'; it has {sorted(splits)}")
    return {name: parts for name, parts in TEST_SETS.items() if all(p in splits for p in parts)}


def run_benchmark(out: str | Path, preset: str = "quick", *, recipe: str | Path | None = None,
                  workers: int | None = None, settings: dict | None = None, features: list[str] | None = None,
                  log=print) -> dict[str, Any]:
    """Run a preset and write the results; ``recipe`` and ``settings`` (keys of ``PRESETS``) replace parts of it,
    ``features`` (stored features of the recipe) limits the classifiers to those."""
    cfg = preset_config(PRESETS, preset, settings)
    recipe = Path(recipe) if recipe else RECIPES / cfg["recipe"]
    parsed = load_recipe(recipe)
    if features is not None:
        unknown = [f for f in features if f not in parsed.features]
        if unknown or not features:
            raise ValueError(f"--features = {','.join(features)!r} must name features the recipe {parsed.name!r} "
                             f"stores: {', '.join(parsed.features)}")
    sets = scored_sets({name: 1 for name in parsed.splits})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n_features = len(features) if features is not None else len(parsed.features)
    learn_s = _learning_estimate_s(cfg, n_features, parsed.splits["train"].size)
    build_min = 60 * estimate_build(parsed)["cpu_hours"] / (workers or os.cpu_count() or 1)
    log(f"estimate: dataset about {build_min:.2g} min (plus 15-25 s of CPU compiling the kernels on a first "
        f"run), classifiers and agents about {learn_s / 60:.2g} min (the costs measured on 2 cores of an AMD EPYC; "
        "CPUs differ 3-5x)")
    t0 = time.perf_counter()
    data = out / "data"
    log(f"[1/3] dataset: {recipe.name} into {data}")
    with progress_bar(recipe.stem) as progress:
        store = build_dataset(recipe, data, workers=workers, progress=progress)
    build_s = time.perf_counter() - t0
    features = [f for f in store.manifest["features"] if features is None or f in features]
    log(f"[2/3] classifiers: {len(features)} features x {len(cfg['seeds'])} seeds, {cfg['epochs']} epochs each, "
        f"scored on {', '.join(sets)}; models into {out / 'models'} (dataset {build_s:.0f} s; classifiers and "
        f"agents about {learn_s / 60:.2g} min more)")
    t1 = time.perf_counter()
    labels = {split: open_split(data, split).labels() for split in store.manifest["splits"]}
    rows, severity, first_models = {}, {}, {}
    with progress_bar("classifiers", unit="model") as progress:
        for i, feature in enumerate(features):
            inputs = {split: load_split(data, split, feature)[0] for split in labels if split != "train"}
            runs = []
            for j, seed in enumerate(cfg["seeds"]):
                model, rec = train_classifier(data, feature, seed=seed, epochs=cfg["epochs"])
                save_model(model, out / "models" / feature / f"seed{seed}", rec)
                first_models.setdefault(feature, model)
                p = {split: predict(model, x)[:, 1] for split, x in inputs.items()}
                runs.append({"p_faulty": p, "parameters": rec["parameters"],
                             "train_samples_per_s": rec["train_samples_per_s"]})
                progress(i * len(cfg["seeds"]) + j + 1, len(features) * len(cfg["seeds"]))
            rows[feature] = _scores(runs, labels, sets)
            severity[feature] = _by_severity(runs, labels)
            log(f"{feature:15s} balanced accuracy " + ", ".join(
                f"{name} {row['balanced_accuracy']['mean']:.3f}" for name, row in rows[feature]["test_sets"].items()))
    train_s = time.perf_counter() - t1
    log(f"[3/3] agents: PPO on GearDiagnosis-v0 x {len(cfg['agent_seeds'])} seeds (classifiers {train_s:.0f} s)")
    t2 = time.perf_counter()
    agents = _agents(data, cfg, log)
    agents_s = time.perf_counter() - t2
    result = {"preset": preset, "recipe": str(recipe), "seeds": list(cfg["seeds"]), "epochs": cfg["epochs"],
              "agent_seeds": list(cfg["agent_seeds"]),
              "splits": store.manifest["splits"], "test_sets": {k: list(v) for k, v in sets.items()},
              "build_s": build_s, "train_s": train_s, "agents_s": agents_s, "models": "models/<feature>/seed<seed>",
              "features": rows,
              "detection_by_severity": {"edges": list(SEVERITY_EDGES), "splits": list(SEVERITY_SPLITS),
                                        "faults": list(LOCAL_FAULTS), "features": severity},
              "agents": agents}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    _figures(result, first_models, data, out)
    return result


CLASSIFIER_S = (1.44, 9.0e-5)
"""Seconds per classifier (training set-up, scoring every set, saving) and per window and epoch of training:
fitted to the quick preset (45 models of 15 epochs on 512 windows: 96 s) and the smoke preset (9 of 10 on 128:
14 s) on 2 cores of an AMD EPYC."""
AGENT_S_PER_STEP = 2.7e-3
"""Seconds per PPO step, its evaluation included: the quick preset's 3 x 4096 steps took 33 s (same CPU)."""


def _learning_estimate_s(cfg: dict, n_features: int, train_windows: int) -> float:
    """About how long the classifiers and agents of a run take [s], at ``CLASSIFIER_S`` and ``AGENT_S_PER_STEP``."""
    models = n_features * len(cfg["seeds"])
    per_model = CLASSIFIER_S[0] + CLASSIFIER_S[1] * cfg["epochs"] * train_windows
    return models * per_model + len(cfg["agent_seeds"]) * cfg["agent_steps"] * AGENT_S_PER_STEP


def _scores(runs: list[dict], labels: dict[str, dict], sets: dict[str, tuple[str, ...]]) -> dict[str, Any]:
    """Per set, each metric over the seeds, from the seeds' p(faulty) on every split."""
    per_set = {}
    for name, parts in sets.items():
        y = np.concatenate([labels[s]["faulty"] for s in parts]).astype(np.int64)
        metrics = []
        for run in runs:
            p = np.concatenate([run["p_faulty"][s] for s in parts])
            metrics.append(classification_metrics(np.stack([1 - p, p], axis=1), y, ["healthy", "faulty"]))
        per_set[name] = {m: _summary([r[m] for r in metrics]) for m in METRICS}
        per_set[name]["detection_rate"] = _summary([r["per_class_recall"]["faulty"] for r in metrics])
        per_set[name]["samples"] = int(y.size)
    return {"parameters": runs[0]["parameters"],
            "train_samples_per_s": float(np.mean([r["train_samples_per_s"] for r in runs])), "test_sets": per_set}


def _by_severity(runs: list[dict], labels: dict[str, dict]) -> dict[str, Any]:
    """Detection rate of the local faults per severity bin (``SEVERITY_EDGES``), over the seeds."""
    parts = [s for s in SEVERITY_SPLITS if s in labels]
    sev = np.concatenate([labels[s]["severity"] for s in parts])
    local = np.isin(np.concatenate([labels[s]["fault_type"] for s in parts]), LOCAL_FAULTS)
    which = np.digitize(sev, SEVERITY_EDGES[1:-1])
    rates = []
    for run in runs:
        declared = np.concatenate([run["p_faulty"][s] for s in parts]) > 0.5
        rates.append([float(declared[local & (which == b)].mean()) if np.any(local & (which == b)) else None
                      for b in range(len(SEVERITY_EDGES) - 1)])
    bins = [_summary([r[b] for r in rates]) for b in range(len(SEVERITY_EDGES) - 1)]
    return {"count": [int(np.sum(local & (which == b))) for b in range(len(bins))],
            "mean": [b["mean"] for b in bins], "ci95": [b["ci95"] for b in bins]}


def _agents(data: Path, cfg: dict, log) -> dict[str, Any]:
    """SB3 PPO agents on GearDiagnosis-v0 replayed from the dataset (one window, spectrum), per seed. The agent
    that chooses how many windows to look at has its own benchmark (``gear_env.active_benchmark``)."""
    import gymnasium as gym

    from gear_env.learn.rl import evaluate_agent, make_agent

    def one_shot(split: str) -> gym.Env:
        return gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(data), split=split)

    name = "PPO, GearDiagnosis-v0 (spectrum, replay)"
    runs = []
    for seed in cfg["agent_seeds"]:
        model = make_agent(one_shot("train"), "ppo", seed)
        model.learn(total_timesteps=cfg["agent_steps"])
        runs.append({split: evaluate_agent(model, one_shot(split), "all", seed + 1)
                     for split in ("validation", "test")})
        log(f"{name} seed {seed}: in {runs[-1]['validation']['balanced_accuracy']:.3f}, "
            f"out {runs[-1]['test']['balanced_accuracy']:.3f}")
    return {name: {
        "in_distribution": _interval([r["validation"]["balanced_accuracy"] for r in runs]),
        "out_of_distribution": _interval([r["test"]["balanced_accuracy"] for r in runs]),
        "mean_windows": _interval([r["test"]["mean_windows"] for r in runs]),
        "timesteps": cfg["agent_steps"], "episodes": {s: runs[0][s]["episodes"] for s in ("validation", "test")},
        "runs": runs,
    }}


def markdown(result: dict[str, Any]) -> str:
    """The results as Markdown tables: one per metric (features x test sets), then the agents."""
    feats = result["features"]
    sets = list(result["test_sets"])
    titles = {"balanced_accuracy": "Balanced accuracy", "auc": "AUC of p(faulty)",
              "false_alarm_rate": "False-alarm rate (healthy declared faulty)"}
    lines = [f"Mean and 95 % interval over seeds {result['seeds']} ({result['epochs']} epochs; "
             f"splits {result['splits']}; models in {result['models']}).", "",
             f"Trivial baselines: {TRIVIAL}.", ""]
    for metric in METRICS:
        lines += [f"{titles[metric]}:", "", "| feature | " + " | ".join(sets) + " |", "|---" * (len(sets) + 1) + "|"]
        for feature, row in feats.items():
            lines.append(f"| {feature} | " + " | ".join(_cell(row["test_sets"][s][metric]) for s in sets) + " |")
        lines.append("")
    sev = result["detection_by_severity"]
    edges = sev["edges"]
    lines += [f"Detection rate of local faults by severity ({' + '.join(sev['splits'])} splits):", "",
              "| feature | " + " | ".join(f"{a:g}-{b:g}" for a, b in zip(edges[:-1], edges[1:], strict=True)) + " |",
              "|---" * len(edges) + "|"]
    for feature, row in sev["features"].items():
        lines.append(f"| {feature} | " + " | ".join("n/a" if m is None else f"{m:.2f}" for m in row["mean"]) + " |")
    counts = next(iter(sev["features"].values()))["count"] if sev["features"] else []
    lines.append("| samples | " + " | ".join(str(c) for c in counts) + " |")
    lines += ["", "Parameters per model: " + ", ".join(f"{f} {row['parameters']:,}" for f, row in feats.items()) + ".",
              "", "SB3 agents (balanced accuracy of their decisions; windows: measurement cost, test split):", "",
              "| agent | in distribution | unseen loads | windows used |", "|---|---|---|---|"]
    for name, row in result.get("agents", {}).items():
        (mi, hi), (mo, ho), (mw, hw) = row["in_distribution"], row["out_of_distribution"], row["mean_windows"]
        lines.append(f"| {name} | {_pm(mi, hi, 3)} | {_pm(mo, ho, 3)} | {_pm(mw, hw, 2)} |")
    if result.get("agents"):
        lines.append("| always 'faulty' (trivial) | 0.500 | 0.500 | 1.00 |")
    return "\n".join(lines) + "\n"


def _pm(mean: float, half: float, digits: int) -> str:
    """``mean +- half-width``, the mean alone where one seed gives no interval."""
    return f"{mean:.{digits}f}" + ("" if math.isnan(half) else f" +- {half:.{digits}f}")


def _figures(result: dict[str, Any], models: dict, data: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    feats, sets = list(result["features"]), list(result["test_sets"])
    x = np.arange(len(feats))
    width = 0.8 / len(sets)
    fig, ax = plt.subplots(figsize=(max(8.0, 1.1 * len(feats)), 4))
    for k, s in enumerate(sets):
        cells = [result["features"][f]["test_sets"][s]["balanced_accuracy"] for f in feats]
        means = np.array([c["mean"] for c in cells], dtype=float)
        halves = np.array([np.nan if c["ci95"][0] is None else c["mean"] - c["ci95"][0] for c in cells])
        ax.bar(x + (k - (len(sets) - 1) / 2) * width, means, width, label=s, yerr=halves, capsize=2)
    ax.axhline(0.5, color="0.5", ls=":", lw=1)
    ax.set(xticks=x, ylim=(0, 1), ylabel="balanced accuracy", title="Healthy vs faulty, 95 % intervals over seeds")
    ax.set_xticklabels(feats, rotation=20)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=110)
    plt.close(fig)

    sev = result["detection_by_severity"]
    edges = np.asarray(sev["edges"])
    centres = 0.5 * (edges[:-1] + edges[1:])
    fig, ax = plt.subplots(figsize=(7, 4))
    for f in feats:
        ax.plot(centres, [np.nan if m is None else m for m in sev["features"][f]["mean"]], marker="o", label=f)
    ax.set(xlabel="severity of the local fault (crack, spall, breakage)", ylabel="detection rate", ylim=(0, 1),
           title=f"Detection against severity ({' + '.join(sev['splits'])}), mean over seeds")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "severity.png", dpi=110)
    plt.close(fig)

    if "confound" in sets:
        fig, ax = plt.subplots(figsize=(max(8.0, 1.1 * len(feats)), 4))
        cells = [result["features"][f]["test_sets"]["confound"] for f in feats]
        ax.bar(x - 0.2, [c["false_alarm_rate"]["mean"] for c in cells], 0.4,
               label="false alarms: healthy, load at a shaft frequency")
        ax.bar(x + 0.2, [c["detection_rate"]["mean"] for c in cells], 0.4, label="detections: fault, constant load")
        ax.set(xticks=x, ylim=(0, 1), ylabel="share declared faulty", title="The load/fault confound")
        ax.set_xticklabels(feats, rotation=20)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "confound.png", dpi=110)
        plt.close(fig)

    # The most confident false alarms of the 2-D maps on the confound's oscillating loads (or the hardest
    # unseen-load cases if the recipe has no confound): what the maps take for a fault.
    split = "confound_load" if "confound" in sets else "test"
    maps = [f for f in feats if len(models[f].input_shape) == 3]
    if not maps:
        return
    reader = open_split(data, split)
    fig, axes = plt.subplots(len(maps), 3, figsize=(10, 2.6 * len(maps)), squeeze=False)
    for row, f in zip(axes, maps, strict=True):
        xt, yt, _, _ = load_split(data, split, f)
        p = predict(models[f], xt)
        wrong = np.flatnonzero(p.argmax(1) != yt)
        hardest = wrong[np.argsort(-p[wrong].max(1))][:3] if wrong.size else np.arange(min(3, len(yt)))
        (ykey, yaxis), (xkey, xaxis) = reader.axes(f).items()
        dB = reader.store.manifest["features"][f]["params"].get("scale") == "dB"
        for ax, i in zip(row, hardest, strict=False):
            v = reader.feature(f)[int(i)][0]
            img = v if dB else 10 * np.log10(np.maximum(np.abs(v), 1e-6 * np.abs(v).max()))
            ax.imshow(img, origin="lower", aspect="auto", extent=(xaxis[0], xaxis[-1], yaxis[0], yaxis[-1]))
            sc = reader.scenario(int(i)).labels
            ax.set_title(f"{f}: {sc['fault_type']}, {sc['load_family']} load, p={p[i].max():.2f}", fontsize=8)
            ax.set(xlabel=xkey, ylabel=ykey)
    fig.tight_layout()
    fig.savefig(out / "hardest.png", dpi=70)
    plt.close(fig)
