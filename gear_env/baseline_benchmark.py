"""The baseline benchmark: diagnosis against the machine's own healthy history, beside diagnosis without it.

On a recipe of machines (``recipes/machines-quick.toml``: each machine 8 healthy baseline windows at mean
loads of 0.5-0.75 of its rating, then 8 later windows at 0.35-0.9, healthy, with a local fault or worn), every
model reads the same stored features of each window (indicators, order spectrum and spectrum, flattened, in
log scale: ``learn.check.feature_matrix``) and is scored on the same later windows of machines it never saw:

- ``trees``: gradient-boosted trees (``HistGradientBoostingClassifier``) on the window alone, trained on the
  training machines' later windows (the baseline-free model of ``gear-env dataset check``);
- ``trees + baseline``: the same trees on the window beside its log-ratio to its machine's baseline mean and
  its z-score over the baseline (``learn.baseline.relative_features``);
- ``novelty``: the machine's own Mahalanobis novelty score (``learn.baseline.Reference``), fitted on its
  baseline alone, never on a fault label; its alarm threshold is the 95th percentile of the training
  machines' leave-one-out baseline scores (healthy data only);
- ``population novelty``: the same score against one reference of the healthy training windows of half the
  training machines, thresholded at the 95th percentile of the other half's (what a novelty detector without
  the machine's history has).

The local-fault task (``faulty``) is scored on the healthy and locally faulty windows: balanced accuracy at
each model's threshold (p > 0.5; the novelty's alarm threshold), AUC, and the detection at 5 % false alarms
(the threshold set on that set's healthy windows), each with a 95 % interval from 1,000 bootstrap resamples
of the machines (a machine's windows share its gearbox: resampling windows would understate the spread).
Wear (``worn``, severity >= ``WEAR_SEVERITY``) is scored as detection at 5 % false alarms against the healthy
windows, by the novelty scores and by trees trained on the ``worn`` label. The false-alarm rate of every
model on healthy later windows whose load lies outside the range of its machine's baseline is reported.

Run:  gear-env benchmark-baseline --out results/baseline  (the figures of docs/baseline.md)
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data import build_dataset, open_split
from gear_env.data.recipe import RECIPES
from gear_env.learn.baseline import Reference, novelty_scores, relative_features
from gear_env.learn.check import balanced_accuracy, feature_matrix
from gear_env.learn.metrics import auc
from gear_env.progress import progress_bar

__all__ = ["MODELS", "SETS", "WEAR_SEVERITY", "markdown", "run_baseline_benchmark"]

SETS = {"in distribution": ("validation",), "unseen loads": ("test",), "unseen gearboxes": ("gearboxes",),
        "confound": ("confound_load", "confound_fault")}
"""The scored sets and the splits each joins."""
MODELS = ("trees", "trees + baseline", "novelty", "population novelty")
WEAR_SEVERITY = 0.1
"""Wear of at least this severity is scored."""
FALSE_ALARMS = 0.05
RESAMPLES = 1000


def run_baseline_benchmark(out: str | Path, *, recipe: str | Path | None = None, workers: int | None = None,
                           log=print) -> dict[str, Any]:
    """Build (or resume) the recipe's dataset into ``out/data``, score every model, write ``results.json``,
    ``results.md`` and ``baseline.png`` into ``out``."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    recipe = Path(recipe) if recipe else RECIPES / "machines-quick.toml"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = out / "data"
    t0 = time.perf_counter()
    log(f"[1/2] dataset: {recipe.name} into {data}")
    with progress_bar(recipe.stem) as progress:
        store = build_dataset(recipe, data, workers=workers, progress=progress)
    build_s = time.perf_counter() - t0
    splits = store.manifest["splits"]
    if store.manifest.get("machines") is None:
        raise ValueError(f"recipe = {recipe}: the baseline benchmark needs a recipe of machines ([machines] table)")
    missing = [s for s in ("train", *{p for parts in SETS.values() for p in parts}) if s not in splits]
    if missing:
        raise ValueError(f"recipe = {recipe} lacks the splits {missing}: the benchmark scores {sorted(SETS)}")
    t1 = time.perf_counter()
    names = list(store.manifest["features"])
    log(f"[2/2] models: {', '.join(MODELS)} on {', '.join(names)} (dataset {build_s:.0f} s)")
    windows = {}
    for split in splits:
        s = open_split(data, split)
        windows[split] = (feature_matrix(s, names), s.labels())

    x, labels = windows["train"]
    rows, rel = relative_features(x, labels)
    trained = {}
    for target in ("faulty", "worn"):
        other = "worn" if target == "faulty" else "faulty"  # the other anomaly is left out of the fit
        keep = ~labels["baseline"] & ~labels[other]
        keep_rel = ~labels[other][rows]
        trained[target] = (
            HistGradientBoostingClassifier(max_iter=200, random_state=0).fit(x[keep], labels[target][keep]),
            HistGradientBoostingClassifier(max_iter=200, random_state=0).fit(rel[keep_rel],
                                                                           labels[target][rows][keep_rel]))
    # The population reference on the healthy windows of half the training machines, its threshold on the
    # other half's (scores of the windows it was fitted on would set it too low).
    healthy = ~labels["faulty"] & ~labels["worn"]
    half = labels["machine"] % 2 == 0
    population = Reference.fit(x[healthy & half], leave_one_out=False)
    _, loo = novelty_scores(x, labels, leave_one_out=True)
    thresholds = {"trees": 0.5, "trees + baseline": 0.5, "novelty": float(np.percentile(loo, 95)),
                  "population novelty": float(np.percentile(population.novelty(x[healthy & ~half]), 95))}

    scored: dict[str, dict[str, np.ndarray]] = {}
    for split in splits:
        if split == "train":
            continue
        xs, ls = windows[split]
        r, rel_s = relative_features(xs, ls)
        _, nov = novelty_scores(xs, ls)
        scores = {"faulty": {"trees": trained["faulty"][0].predict_proba(xs[r])[:, 1],
                             "trees + baseline": trained["faulty"][1].predict_proba(rel_s)[:, 1]},
                  "worn": {"trees": trained["worn"][0].predict_proba(xs[r])[:, 1],
                           "trees + baseline": trained["worn"][1].predict_proba(rel_s)[:, 1]}}
        for target in scores:
            scores[target] |= {"novelty": nov, "population novelty": population.novelty(xs[r])}
        lf = ls["load_fraction"]
        outside = np.zeros(r.size, bool)
        for m in np.unique(ls["machine"][r]):
            base = lf[(ls["machine"] == m) & ls["baseline"]]
            own = ls["machine"][r] == m
            outside[own] = (lf[r][own] < base.min()) | (lf[r][own] > base.max())
        scored[split] = {"scores": scores, "faulty": ls["faulty"][r], "worn": ls["worn"][r] &
                         (ls["severity"][r] >= WEAR_SEVERITY), "any_wear": ls["worn"][r],
                         "machine": ls["machine"][r], "outside": outside}
    fit_s = time.perf_counter() - t1

    result: dict[str, Any] = {"recipe": str(recipe), "splits": splits, "machines": store.manifest["machines"],
                              "features": names, "windows_scored": "later windows of unseen machines",
                              "thresholds": thresholds, "build_s": build_s, "fit_s": fit_s, "sets": {},
                              "wear": {}, "outside_baseline_false_alarms": {}}
    for name, parts in SETS.items():
        joined = _join([scored[p] for p in parts])
        keep = ~joined["any_wear"]
        result["sets"][name] = {
            "windows": int(keep.sum()), "machines": int(np.unique(joined["machine"][keep]).size),
            "models": {m: _scores(joined["scores"]["faulty"][m][keep], joined["faulty"][keep],
                                  joined["machine"][keep], thresholds[m]) for m in MODELS}}
    wear_sets = [scored[p] for p in ("validation", "test", "gearboxes")]
    joined = _join(wear_sets)
    keep = joined["worn"] | (~joined["faulty"] & ~joined["any_wear"])
    result["wear"] = {"severity_at_least": WEAR_SEVERITY, "sets": ["in distribution", "unseen loads",
                                                                   "unseen gearboxes"],
                      "worn_windows": int(joined["worn"].sum()),
                      "models": {m: _scores(joined["scores"]["worn"][m][keep], joined["worn"][keep],
                                            joined["machine"][keep], thresholds[m]) for m in MODELS}}
    healthy_out = ~joined["faulty"] & ~joined["any_wear"] & joined["outside"]
    result["outside_baseline_false_alarms"] = {
        "windows": int(healthy_out.sum()),
        "models": {m: float(np.mean(joined["scores"]["faulty"][m][healthy_out] > thresholds[m]))
                   if healthy_out.any() else None for m in MODELS}}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    _figure(result, out / "baseline.png")
    return result


def _join(parts: list[dict]) -> dict:
    joined = {key: np.concatenate([p[key] for p in parts]) for key in ("faulty", "worn", "any_wear", "outside")}
    # Machines of different splits are different machines: offset their indices apart.
    joined["machine"] = np.concatenate([p["machine"] + 10**6 * i for i, p in enumerate(parts)])
    joined["scores"] = {t: {m: np.concatenate([p["scores"][t][m] for p in parts]) for m in MODELS}
                        for t in ("faulty", "worn")}
    return joined


def _scores(score: np.ndarray, y: np.ndarray, machine: np.ndarray, threshold: float) -> dict[str, Any]:
    """BA at ``threshold``, AUC and detection at 5 % false alarms, with machine-bootstrap intervals."""
    def measure(i: np.ndarray) -> tuple[float, float, float]:
        s, t = score[i], y[i]
        if t.all() or not t.any():
            return np.nan, np.nan, np.nan
        at = np.percentile(s[~t], 100 * (1 - FALSE_ALARMS))
        return balanced_accuracy((s > threshold).astype(float), t), auc(s, t), float(np.mean(s[t] > at))

    ids = np.unique(machine)
    members = [np.flatnonzero(machine == m) for m in ids]
    rng = np.random.default_rng(0)
    draws = np.array([measure(np.concatenate([members[j] for j in rng.integers(0, ids.size, ids.size)]))
                      for _ in range(RESAMPLES)])
    point = measure(np.arange(y.size))
    out = {}
    for k, key in enumerate(("balanced_accuracy", "auc", "detection_at_5pct_false_alarms")):
        finite = draws[:, k][np.isfinite(draws[:, k])]
        out[key] = point[k]
        out[f"{key}_95"] = [float(np.percentile(finite, 2.5)), float(np.percentile(finite, 97.5))]
    out["false_alarm_rate"] = float(np.mean(score[~y] > threshold)) if (~y).any() else None
    return out


def _cell(m: dict, key: str) -> str:
    lo, hi = m[f"{key}_95"]
    return f"{m[key]:.3f} [{lo:.2f}, {hi:.2f}]"


def markdown(result: dict[str, Any]) -> str:
    """The results as Markdown tables."""
    lines = ["| set | model | balanced accuracy | AUC | detection at 5 % FA | false alarms |",
             "|---|---|---|---|---|---|"]
    for name, row in result["sets"].items():
        for model, m in row["models"].items():
            lines.append(f"| {name} ({row['machines']} machines, {row['windows']} windows) | {model} | "
                         f"{_cell(m, 'balanced_accuracy')} | {_cell(m, 'auc')} | "
                         f"{_cell(m, 'detection_at_5pct_false_alarms')} | {m['false_alarm_rate']:.3f} |")
    wear = result["wear"]
    lines += ["", f"Wear of severity >= {wear['severity_at_least']} ({wear['worn_windows']} worn windows; "
              f"{', '.join(wear['sets'])}), against the healthy windows:", "",
              "| model | AUC | detection at 5 % FA |", "|---|---|---|"]
    lines += [f"| {model} | {_cell(m, 'auc')} | {_cell(m, 'detection_at_5pct_false_alarms')} |"
              for model, m in wear["models"].items()]
    fa = result["outside_baseline_false_alarms"]
    lines += ["", f"False alarms on healthy later windows at loads outside their machine's baseline range "
              f"({fa['windows']} windows): " + ", ".join(
                  f"{model} {v:.3f}" for model, v in fa["models"].items() if v is not None), ""]
    return "\n".join(lines)


def _figure(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = list(result["sets"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    width = 0.8 / len(MODELS)
    for ax, key, title in ((axes[0], "balanced_accuracy", "balanced accuracy (local faults)"),
                           (axes[1], "auc", "AUC (local faults)")):
        for j, model in enumerate(MODELS):
            vals = [result["sets"][s]["models"][model] for s in sets]
            mid = np.array([v[key] for v in vals])
            lo = mid - np.array([v[f"{key}_95"][0] for v in vals])
            hi = np.array([v[f"{key}_95"][1] for v in vals]) - mid
            ax.bar(np.arange(len(sets)) + (j - (len(MODELS) - 1) / 2) * width, mid, width, yerr=[lo, hi],
                   capsize=2, label=model)
        ax.axhline(0.5, color="k", lw=0.8, ls=":")
        ax.set_xticks(np.arange(len(sets)), sets, fontsize=8)
        ax.set_ylim(0.3, 1.0)
        ax.set_title(title, fontsize=10)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Against the machine's own baseline (95 % machine-bootstrap intervals)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
