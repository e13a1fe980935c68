"""The active-diagnosis benchmark: does an agent that chooses when to stop looking need fewer windows?

Builds (or reuses) two datasets of the realistic task: single 0.25 s windows (``active-windows``), on
which a fixed per-window classifier is trained (the condition indicators, the package's own
``train_classifier``), and 2 s episodes of 8 such windows (``active-episodes``: train, validation, and
a test split of load families and frequencies neither saw). Every window of every episode is scored
once by the classifier: its log-odds of a fault, the ``"posterior"`` observation of
``GearActiveDiagnosis-v0`` replayed from the episodes.

Compared on the same episodes, by balanced accuracy against the mean number of windows used:

- **fixed-k classifiers**, k = 1 .. 8: faulty where the mean log-odds of the first k windows exceeds a
  threshold, chosen per k on the train split (the agents' episodes) for the best balanced accuracy;
- **Wald's sequential test** (``sequential_test``), a hand-made adaptive rule for reference: stop once the
  summed log-odds (less the k = 1 threshold) leave +-bound, at a few bounds;
- **the agent**: sb3-contrib's ``RecurrentPPO`` (an LSTM policy) trained on the train split, at several
  window costs, over seeds; symmetric decision costs (1 for any wrong answer, 0 for a right one), so that
  with fault probability 0.5 its expected reward is minus the error rate minus the windows' cost. Its
  learning curve is the mean episode reward over training.

The ``levels`` preset asks whether looking *elsewhere* pays: each episode is one machine in one condition
recorded at 4 load levels (``active-levels``, a recipe of machines with a shared fault), the agent chooses
the level of every window (``GearActiveDiagnosis-v0`` with ``loads = 4``), and the fixed-k rules read
either the first level's windows or windows spread over the levels (window i of level i mod 4).

The rules' balanced accuracies come with a 95 % bootstrap interval over the split's episodes, the agents'
with a 95 % interval over seeds. Also reported: how the windows' log-odds spread within and between
episodes (``evidence_spread``). Writes
``results.json``, ``results.md``, ``accuracy_vs_windows.png`` and ``learning_curves.png``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data import build_dataset, load_recipe
from gear_env.data.recipe import RECIPES
from gear_env.learn.metrics import balanced_accuracy, bootstrap_interval
from gear_env.progress import progress_bar

__all__ = ["PRESETS", "SAME_LOAD", "SPREAD", "decide_k", "fixed_k", "paired_difference", "run_active_benchmark",
           "sequential_test", "tune_threshold", "window_orders"]

_QUICK: dict[str, Any] = {
    "windows_recipe": "active-windows.toml", "episodes_recipe": "active-episodes.toml", "loads": 1,
    "classifier_feature": "indicators", "classifier_epochs": 30, "max_windows": 8,
    "window_costs": (0.0, 0.005, 0.02), "seeds": (0, 1, 2), "timesteps": 40_960,
    "sequential_bounds": (0.5, 1.0, 2.0, 4.0),
    "agent_kwargs": {"n_steps": 2048, "batch_size": 256, "n_epochs": 4, "ent_coef": 0.05, "gamma": 1.0,
                     "policy_kwargs": {"lstm_hidden_size": 32, "net_arch": [32]}}}
PRESETS: dict[str, dict[str, Any]] = {
    "quick": _QUICK,
    # Each episode a machine at 4 load levels (datasets/active-levels.toml): the agent chooses the level of each
    # window, the rules read the first level or spread their windows over the levels.
    "levels": _QUICK | {"episodes_recipe": "active-levels.toml", "loads": 4, "window_costs": (0.0, 0.005)},
}
SAME_LOAD, SPREAD = "same load", "spread over loads"
"""The orders in which fixed-k rules read an episode's windows: its first load level's windows 1 .. k, or (with
load levels) window i of level i mod L."""
SCORED = ("validation", "test")
"""The splits every rule and agent is scored on: in distribution and unseen loads (train tunes and trains)."""
SYMMETRIC = [[0.0, 1.0], [1.0, 0.0]]
"""Decision costs of the benchmark: any wrong answer costs 1 (with balanced classes: reward = accuracy - 1)."""


def tune_threshold(scores: np.ndarray, truth: np.ndarray) -> float:
    """The threshold t (faulty where score > t) with the best balanced accuracy on (scores, truth); of equal
    ones, the nearest to 0 (the classifier's own p = 0.5)."""
    s = np.unique(scores)
    candidates = np.concatenate([[0.0], [s[0] - 1.0], (s[:-1] + s[1:]) / 2, [s[-1] + 1.0]])
    acc = np.array([balanced_accuracy((scores > t).astype(int), truth) for t in candidates])
    best = np.flatnonzero(acc >= acc.max() - 1e-12)
    return float(candidates[best[np.argmin(np.abs(candidates[best]))]])


def fixed_k(log_odds: np.ndarray, truth: np.ndarray, k: int, threshold: float,
            k1: np.ndarray | None = None) -> dict[str, Any]:
    """Balanced accuracy (and its ``bootstrap_interval``) of deciding on the mean log-odds of the first ``k``
    windows, (episodes, windows); with ``k1``, fixed k = 1's decisions on the same episodes, also
    ``minus_k1``, the ``paired_difference``: what the k - 1 more windows gain."""
    declared = decide_k(log_odds, k, threshold)
    return {"k": k, "threshold": threshold,
            **_scores(declared, truth, k1, false_alarm_rate=float(np.mean(declared[truth == 0] == 1)))}


def _scores(declared: np.ndarray, truth: np.ndarray, k1: np.ndarray | None, **more: float) -> dict[str, Any]:
    """A rule's balanced accuracy, its ``bootstrap_interval``, ``more`` and, with ``k1``, its ``minus_k1``."""
    return {"balanced_accuracy": balanced_accuracy(declared, truth), "ci95": bootstrap_interval(declared, truth),
            **more, **({} if k1 is None else {"minus_k1": paired_difference(declared, truth, k1)})}


def paired_difference(declared: np.ndarray, truth: np.ndarray, baseline: np.ndarray) -> dict[str, Any]:
    """The balanced accuracy of ``declared`` (samples,) or (runs, samples: their mean) minus ``baseline``'s, on
    the same samples, with its 95 % ``bootstrap_interval`` (both resampled together)."""
    runs = np.atleast_2d(declared)
    return {"mean": float(np.mean([balanced_accuracy(r, truth) for r in runs]) - balanced_accuracy(baseline, truth)),
            "ci95": bootstrap_interval(runs, truth, baseline=baseline)}


def decide_k(log_odds: np.ndarray, k: int, threshold: float) -> np.ndarray:
    """Faulty (1) where the mean log-odds of the first ``k`` windows, (episodes, windows), exceeds ``threshold``."""
    return (log_odds[:, :k].mean(axis=1) > threshold).astype(int)


def window_orders(log_odds: np.ndarray) -> dict[str, np.ndarray]:
    """An episode's log-odds (episodes, load levels, windows) in the orders fixed-k rules read them
    (``SAME_LOAD``, and with more than one level ``SPREAD``): (episodes, windows) each."""
    levels, w = log_odds.shape[1:]
    orders = {SAME_LOAD: log_odds[:, 0, :]}
    if levels > 1:
        i = np.arange(w)
        orders[SPREAD] = log_odds[:, i % levels, i // levels]
    return orders


def evidence_spread(log_odds: np.ndarray) -> dict[str, float]:
    """How the windows' log-odds (episodes, windows) vary: within an episode (the mean over episodes of the
    variance over its windows, what more windows average away) and between episodes (the variance of the
    episodes' means, what they do not)."""
    return {"within_episode_variance": float(np.mean(log_odds.var(axis=1))),
            "between_episode_variance": float(log_odds.mean(axis=1).var()),
            "mean_absolute_log_odds": float(np.mean(np.abs(log_odds)))}


def sequential_test(log_odds: np.ndarray, truth: np.ndarray, threshold: float, bound: float,
                    k1: np.ndarray | None = None) -> dict[str, Any]:
    """Wald's sequential test on the windows' log-odds, (episodes, windows): stop at the first window k where
    |sum over the first k of (log-odds - threshold)| > bound (or at the last), faulty where the sum is > 0;
    ``k1`` as in ``fixed_k``."""
    sums = np.cumsum(log_odds - threshold, axis=1)
    out = np.abs(sums) > bound
    out[:, -1] = True
    stop = np.argmax(out, axis=1)
    declared = (sums[np.arange(len(sums)), stop] > 0).astype(int)
    return {"bound": bound, "threshold": threshold, "mean_windows": float(np.mean(stop + 1)),
            **_scores(declared, truth, k1)}


def _build(recipe: Path, out: Path, workers: int | None) -> None:
    with progress_bar(recipe.stem) as progress:
        build_dataset(recipe, out, workers=workers, progress=progress)


def run_active_benchmark(out: str | Path, preset: str = "quick", *, recipes: dict[str, str | Path] | None = None,
                         workers: int | None = None, settings: dict | None = None, log=print) -> dict[str, Any]:
    """Run a preset and write the results; ``recipes`` (``"windows"``, ``"episodes"``) and ``settings`` (keys
    of ``PRESETS``) replace parts of it."""
    import gymnasium as gym

    from gear_env.benchmark import preset_config
    from gear_env.learn import save_model, train_classifier

    cfg = preset_config(PRESETS, preset, settings)
    paths = {"windows": RECIPES / cfg["windows_recipe"], "episodes": RECIPES / cfg["episodes_recipe"]}
    paths |= {k: Path(v) for k, v in (recipes or {}).items()}
    splits = set(load_recipe(paths["episodes"]).splits)
    if not {"train", "validation", "test"} <= splits:
        raise ValueError(f"the episodes recipe {paths['episodes']} needs splits train, validation and test; it has "
                         f"{sorted(splits)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w = cfg["max_windows"]
    t0 = time.perf_counter()
    log(f"[1/4] datasets: {paths['windows'].name}, {paths['episodes'].name} into {out}")
    _build(paths["windows"], out / "windows", workers)
    _build(paths["episodes"], out / "episodes", workers)
    build_s = time.perf_counter() - t0
    log(f"[2/4] per-window classifier: {cfg['classifier_feature']}, {cfg['classifier_epochs']} epochs "
        f"(datasets {build_s:.0f} s)")
    t1 = time.perf_counter()
    model, record = train_classifier(out / "windows", cfg["classifier_feature"], epochs=cfg["classifier_epochs"])
    save_model(model, out / "classifier", record)
    envs = {}
    with progress_bar("episodes scored", unit="split") as progress:
        for i, split in enumerate(("train", "validation", "test")):
            envs[split] = gym.make("gear_env:GearActiveDiagnosis-v0", observation="posterior",
                                   classifier=str(out / "classifier"), dataset=str(out / "episodes"), split=split,
                                   max_windows=w, costs=SYMMETRIC, loads=cfg["loads"])
            progress(i + 1, 3)
    evidence = {split: (np.stack([looks[:, :, 0, 0] for looks in env.replay.looks]),
                        np.array([info["true_class"] for info in env.replay.infos]))
                for split, env in envs.items()}
    classifier_s = time.perf_counter() - t1
    spread = {split: evidence_spread(log_odds[:, 0]) for split, (log_odds, _) in evidence.items()}
    orders = {split: window_orders(log_odds) for split, (log_odds, _) in evidence.items()}
    truths = {split: truth for split, (_, truth) in evidence.items()}
    fixed, rules, thresholds = {}, {}, {}
    for order in orders["train"]:
        # Tuned on the agents' own episodes, so that no rule has seen the splits it is scored on.
        t = thresholds[order] = [tune_threshold(orders["train"][order][:, :k].mean(axis=1), truths["train"])
                                 for k in range(1, w + 1)]
        rules[order] = {split: [decide_k(orders[split][order], k, t[k - 1]) for k in range(1, w + 1)]
                        for split in SCORED}
        fixed[order] = {split: [fixed_k(orders[split][order], truths[split], k, t[k - 1], rules[SAME_LOAD][split][0])
                                for k in range(1, w + 1)] for split in SCORED}
    sequential = {split: [sequential_test(orders[split][SAME_LOAD], truths[split], thresholds[SAME_LOAD][0], b,
                                          rules[SAME_LOAD][split][0]) for b in cfg["sequential_bounds"]]
                  for split in SCORED}
    for order, rows in fixed.items():
        log(f"[3/4] fixed-k, {order} (classifier and scoring {classifier_s:.0f} s): test balanced accuracy " +
            ", ".join(f"k={r['k']} {r['balanced_accuracy']:.3f}" for r in rows["test"]))
    log(f"[4/4] agents: RecurrentPPO x {len(cfg['window_costs'])} window costs x {len(cfg['seeds'])} seeds, "
        f"{cfg['timesteps']} steps each")
    t2 = time.perf_counter()
    agents, decisions = _agents(envs, cfg, log)
    agents_s = time.perf_counter() - t2
    result = {"preset": preset, "recipes": {k: str(v) for k, v in paths.items()}, "max_windows": w,
              "loads": cfg["loads"],
              "classifier": {"feature": cfg["classifier_feature"], "epochs": cfg["classifier_epochs"],
                             "folder": "classifier"},
              "episodes": {split: int(len(e[1])) for split, e in evidence.items()},
              "build_s": build_s, "classifier_s": classifier_s, "agents_s": agents_s,
              "evidence_spread": spread, "fixed_k": fixed[SAME_LOAD], "sequential_test": sequential,
              **({"fixed_k_spread": fixed[SPREAD]} if SPREAD in fixed else {}), "agents": agents,
              "summary": summarize(fixed, agents, cfg["window_costs"], decisions, rules, truths)}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "results.md").write_text(markdown(result))
    _figures(result, out)
    return result


def _agents(envs: dict, cfg: dict, log) -> tuple[list[dict[str, Any]], dict[str, dict[float, list[np.ndarray]]]]:
    """RecurrentPPO per window cost and seed on the train split's episodes, scored on ``SCORED``; and per split
    and window cost, each seed's decisions on its episodes."""
    import torch

    from gear_env.learn.rl import LearningCurve, episode_scores, make_agent, play_episodes

    runs, agents, decisions = len(cfg["window_costs"]) * len(cfg["seeds"]), [], {split: {} for split in SCORED}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a 32-unit LSTM gains nothing from threads: two runs side by side went 2.4x faster
    try:
        with progress_bar("agents", unit="agent") as progress:
            for i, cost in enumerate(cfg["window_costs"]):
                for j, seed in enumerate(cfg["seeds"]):
                    for env in envs.values():
                        env.window_cost = cost
                    agent = make_agent(envs["train"], "recurrent_ppo", seed, **cfg["agent_kwargs"])
                    curve = LearningCurve()
                    agent.learn(total_timesteps=cfg["timesteps"], callback=curve)
                    played = {split: play_episodes(agent, envs[split], "all", seed + 1) for split in SCORED}
                    scores = {split: episode_scores(p) for split, p in played.items()}
                    for split, p in played.items():
                        decisions[split].setdefault(cost, []).append(p["declared"])
                    agents.append({"window_cost": cost, "seed": seed, "learning_curve": curve.points, **scores})
                    progress(i * len(cfg["seeds"]) + j + 1, runs)
                    log(f"window cost {cost:g} seed {seed}: test balanced accuracy "
                        f"{scores['test']['balanced_accuracy']:.3f} with {scores['test']['mean_windows']:.2f} windows")
    finally:
        torch.set_num_threads(threads)
    return agents, decisions


def summarize(fixed: dict[str, dict[str, list[dict]]], agents: list[dict], costs,
              decisions: dict[str, dict[float, list[np.ndarray]]], rules: dict[str, dict[str, list[np.ndarray]]],
              truths: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per window cost, the agents' mean (and per-seed) balanced accuracy and windows, and per split their mean
    minus fixed k = 1's and minus the split's best fixed k's, paired on the same episodes (``fixed`` and
    ``rules`` per order (``SAME_LOAD``, ``SPREAD``) and split: fixed k's rows and decisions for k = 1 ..;
    ``decisions`` per split and cost, the seeds' decisions); the best fixed k on test; and the verdict of the
    goal: an agent within 0.01 of the best fixed-k accuracy with at most half of its windows."""
    from gear_env.benchmark import _summary

    def best(split: str) -> dict[str, Any]:
        return max(({"order": order} | r for order, rows in fixed.items() for r in rows[split]),
                   key=lambda r: r["balanced_accuracy"])

    top = best("test")
    per_cost = {}
    for cost in costs:
        runs = [a for a in agents if a["window_cost"] == cost]
        per_cost[f"{cost:g}"] = {
            split: {"balanced_accuracy": _summary([r[split]["balanced_accuracy"] for r in runs]),
                    "mean_windows": _summary([r[split]["mean_windows"] for r in runs])}
            for split in SCORED}
        for split in SCORED:
            b = best(split)
            for name, order, k in (("minus_k1", SAME_LOAD, 1), ("minus_best_fixed_k", b["order"], b["k"])):
                per_cost[f"{cost:g}"][split][name] = {
                    "order": order, "k": k,
                    **paired_difference(np.stack(decisions[split][cost]), truths[split], rules[order][split][k - 1])}
    meets = [c for c, row in per_cost.items()
             if row["test"]["balanced_accuracy"]["mean"] >= top["balanced_accuracy"] - 0.01
             and row["test"]["mean_windows"]["mean"] <= top["k"] / 2]
    return {"best_fixed_k_test": top, "agents": per_cost, "goal_met_at_window_costs": meets}


def _fixed_rows(result: dict[str, Any]) -> list[tuple[str, dict, dict]]:
    """(rule's name, its validation row, its test row) of every fixed-k rule of a result."""
    spread = f"fixed k = {{k}} spread over {result.get('loads', 1)} loads"
    return [(name.format(k=test["k"]), val, test)
            for key, name in (("fixed_k", "fixed k = {k}"), ("fixed_k_spread", spread)) if key in result
            for val, test in zip(result[key]["validation"], result[key]["test"], strict=True)]


def markdown(result: dict[str, Any]) -> str:
    """The comparison as Markdown tables: fixed k (of one load, and spread over the load levels where an episode
    has them), the sequential test and the agent per window cost (mean +- 95 % over seeds); then each minus
    fixed k = 1, and the agents minus the best fixed k, paired on the episodes."""
    from gear_env.benchmark import _cell

    def rule(r: dict[str, Any]) -> str:
        return f"{r['balanced_accuracy']:.3f} ({r['ci95'][0]:.3f}-{r['ci95'][1]:.3f})"

    def diff(d: dict[str, Any]) -> str:
        return f"{d['mean']:+.3f} ({d['ci95'][0]:+.3f} to {d['ci95'][1]:+.3f})"

    def named(d: dict[str, Any]) -> str:
        return f"k = {d['k']}" + (f", {d['order']}" if d.get("order", SAME_LOAD) != SAME_LOAD else "")

    fixed = _fixed_rows(result)
    lines = ["| decision rule | windows used (test) | balanced accuracy, in distribution | balanced accuracy, "
             "unseen loads |", "|---|---|---|---|"]
    for name, val, test in fixed:
        lines.append(f"| {name} (mean log-odds > {test['threshold']:.2f}) | {test['k']} | {rule(val)} | "
                     f"{rule(test)} |")
    for val, test in zip(result["sequential_test"]["validation"], result["sequential_test"]["test"], strict=True):
        lines.append(f"| sequential test, bound {test['bound']:g} | {test['mean_windows']:.2f} | {rule(val)} | "
                     f"{rule(test)} |")
    for cost, row in result["summary"]["agents"].items():
        lines.append(f"| RecurrentPPO, window cost {cost} | {_cell(row['test']['mean_windows'])} | "
                     f"{_cell(row['validation']['balanced_accuracy'])} | {_cell(row['test']['balanced_accuracy'])} |")
    s = result["summary"]
    best = s["best_fixed_k_test"]
    spread = result["evidence_spread"]["test"]
    lines += ["", "Rules: balanced accuracy (95 % bootstrap interval over the split's episodes), thresholds tuned on "
              "the train split. Agents: mean +- 95 % interval over seeds."]
    if result.get("loads", 1) > 1:
        lines += ["", f"Each episode is one machine in one condition at {result['loads']} load levels; the agent "
                  "chooses the level of each window; \"spread over loads\" reads window i of level i mod "
                  f"{result['loads']}, the other rules the first level."]
    lines += ["", f"Log-odds of the windows of an unseen-load episode (its first load level): variance "
              f"{spread['within_episode_variance']:.2f} within an episode, {spread['between_episode_variance']:.2f} "
              "between episodes' means."]
    lines += ["", f"Best fixed k on unseen loads: {named(best)}, {best['balanced_accuracy']:.3f}. Goal (within 0.01 "
              f"of it with at most {best['k'] / 2:g} windows) met at window costs: "
              f"{', '.join(s['goal_met_at_window_costs']) or 'none'}."]
    lines += ["", "Balanced accuracy minus fixed k = 1's on the same episodes (95 % paired bootstrap interval: the "
              "episodes resampled for both), what the more windows gain:", "",
              "| decision rule | in distribution | unseen loads |", "|---|---|---|"]
    for name, val, test in fixed:
        if name != "fixed k = 1":
            lines.append(f"| {name} | {diff(val['minus_k1'])} | {diff(test['minus_k1'])} |")
    for val, test in zip(result["sequential_test"]["validation"], result["sequential_test"]["test"], strict=True):
        lines.append(f"| sequential test, bound {test['bound']:g} | {diff(val['minus_k1'])} | "
                     f"{diff(test['minus_k1'])} |")
    for cost, row in s["agents"].items():
        lines.append(f"| RecurrentPPO, window cost {cost} (mean over seeds) | {diff(row['validation']['minus_k1'])} | "
                     f"{diff(row['test']['minus_k1'])} |")
    first = next(iter(s["agents"].values()))
    lines += ["", "The agents minus the split's best fixed k, paired as above:", "",
              f"| agent | in distribution ({named(first['validation']['minus_best_fixed_k'])}) | unseen loads "
              f"({named(first['test']['minus_best_fixed_k'])}) |", "|---|---|---|"]
    for cost, row in s["agents"].items():
        lines.append(f"| RecurrentPPO, window cost {cost} | {diff(row['validation']['minus_best_fixed_k'])} | "
                     f"{diff(row['test']['minus_best_fixed_k'])} |")
    return "\n".join(lines) + "\n"


def _figures(result: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = (("fixed_k", "k", "fixed k"), ("fixed_k_spread", "tab:brown", "fixed k spread over loads"))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, split, title in ((axes[0], "validation", "in distribution"), (axes[1], "test", "unseen loads")):
        for key, color, name in families:
            if key in result:
                rows = result[key][split]
                acc = np.array([r["balanced_accuracy"] for r in rows])
                spread = np.abs(np.array([r["ci95"] for r in rows]).T - acc)
                ax.errorbar([r["k"] for r in rows], acc, yerr=spread, fmt="o-", color=color, capsize=2,
                            label=f"{name} (95 % bootstrap interval)")
        seq = result["sequential_test"][split]
        ax.plot([r["mean_windows"] for r in seq], [r["balanced_accuracy"] for r in seq], "s--", color="grey",
                label="sequential test, bounds " + ", ".join(f"{r['bound']:g}" for r in seq))
        for i, (cost, row) in enumerate(result["summary"]["agents"].items()):
            xs, ys = row[split]["mean_windows"]["per_seed"], row[split]["balanced_accuracy"]["per_seed"]
            ax.scatter(xs, ys, color=f"C{i}", label=f"RecurrentPPO, window cost {cost}")
        ax.axhline(0.5, color="grey", lw=0.5)
        ax.set(xlabel="mean windows used", title=title)
    axes[0].set_ylabel("balanced accuracy")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "accuracy_vs_windows.png", dpi=70)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    costs = list(result["summary"]["agents"])
    for a in result["agents"]:
        if a["learning_curve"]:
            steps, reward = zip(*a["learning_curve"], strict=True)
            ax.plot(steps, reward, color=f"C{costs.index(format(a['window_cost'], 'g'))}", lw=0.8)
    for i, cost in enumerate(costs):
        ax.plot([], [], color=f"C{i}", label=f"window cost {cost}")
    ax.legend(fontsize=8)
    ax.set(xlabel="timesteps", ylabel="mean episode reward (last 100 episodes)",
           title="RecurrentPPO learning curves, one line per seed")
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=70)
    plt.close(fig)
