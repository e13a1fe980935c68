"""What both diagnosis environments share: configuration, classes and costs, observations, replay, rendering."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import fields, replace
from typing import Any

import numpy as np
from gymnasium import spaces

from gear_env.data.read import FAULT_CLASSES, DatasetSplit
from gear_env.envs.observation import OBSERVATION_KINDS, Observer
from gear_env.sampler import Machine, ScenarioSampler
from gear_env.scenario import Scenario
from gear_env.serialize import from_dict, to_dict

__all__ = ["Diagnosis", "base_info", "class_of", "default_costs", "fresh"]

CLASS_SETS = {"binary": ("healthy", "faulty"), "fault_type": FAULT_CLASSES}


def default_costs(classes: Sequence[str]) -> np.ndarray:
    """Cost of declaring column j when the truth is row i: 0 when right, 5 for a missed fault
    (faulty declared healthy), 1 for a false alarm or a wrong fault type."""
    k = len(classes)
    cost = np.ones((k, k)) - np.eye(k)
    cost[1:, 0] = 5.0
    return cost


def base_info(diagnosis: Diagnosis, scenario: Scenario) -> dict[str, Any]:
    """An episode's info before its decision: the true class, the scenario's labels and its JSON. Labels that
    do not apply (None, or NaN for an absent nuisance) are left out: NaN != NaN would make equal infos differ."""
    labels = scenario.labels
    present = {k: v for k, v in labels.items() if v is not None and not (isinstance(v, float) and math.isnan(v))}
    return {"true_class": class_of(labels, diagnosis.classes), **present,
            "scenario_json": scenario.to_json(indent=None)}


def class_of(labels: dict[str, Any], classes: Sequence[str]) -> int:
    """Index of a scenario's true class."""
    if tuple(classes) == CLASS_SETS["binary"]:
        return int(labels["faulty"])
    return classes.index(labels["fault_type"] if labels["faulty"] or labels["worn"] else "healthy")


class Diagnosis:
    """Validated configuration and the machinery both envs use.

    Args:
        observation: an observation kind or a list of them (a ``Dict`` space); None: the env observes itself.
        classes: ``"binary"`` (healthy/faulty) or ``"fault_type"`` (healthy + the fault kinds).
        costs: (k, k) matrix, cost of declaring j when the truth is i (rewards are minus costs).
        sampler: a ``ScenarioSampler`` or a dict of its fields (default: 0.5 s windows, y1, all loads
            and local faults on the calibrated realistic task, the exact solver).
        dataset, split: replay episodes from a built dataset that stores signals instead of simulating.
        baseline: k > 0: each episode's machine also shows k healthy windows of its own history (one
            observation kind only); in replay mode the dataset must be one of machines.
        baseline_sampler: ScenarioSampler fields of the history's windows (``data.recipe.BASELINE_FIELDS``:
            its loads and noise); they are always healthy.
    """

    def __init__(self, observation: str | Sequence[str] | None = "swvd", classes: str = "binary",
                 costs: Sequence[Sequence[float]] | None = None, sampler: ScenarioSampler | dict | None = None,
                 dataset: str | None = None, split: str = "train", baseline: int = 0,
                 baseline_sampler: dict | None = None):
        kinds = [] if observation is None else [observation] if isinstance(observation, str) else list(observation)
        if observation is not None and (not kinds or len(set(kinds)) != len(kinds)):
            raise ValueError(f"observation = {observation!r} must be a kind or a non-empty list of distinct kinds "
                             f"from {OBSERVATION_KINDS}")
        if classes not in CLASS_SETS:
            raise ValueError(f"classes = {classes!r} must be one of {list(CLASS_SETS)}")
        self.classes = CLASS_SETS[classes]
        k = len(self.classes)
        try:
            cost = default_costs(self.classes) if costs is None else np.asarray(costs, dtype=float)
        except (TypeError, ValueError):
            cost = np.full((0, 0), np.nan)  # not numbers: refused below with the others
        if cost.shape != (k, k) or not np.all(np.isfinite(cost)) or np.any(cost < 0):
            raise ValueError(f"costs must be a {k} x {k} matrix of finite, non-negative numbers; got {costs!r}")
        self.costs = cost
        if dataset is None and split != "train":
            raise ValueError(f"split = {split!r} applies to replay mode only: give dataset= too (without it the "
                             "env simulates every episode)")
        if dataset is not None and sampler is None:  # replay: windows as the dataset stores them
            m = DatasetSplit(dataset, split).store.manifest
            sampler = {"duration_s": m["duration_s"], "sample_rate_Hz": m["sample_rate_Hz"],
                       "channels": m["channels"]}
        self.sampler = _sampler(sampler)
        self.window_s = self.sampler.duration_s
        fs = self.sampler.sample_rate_Hz
        self.n = int(round(self.window_s * fs))
        channels = len(self.sampler.channels)
        teeth = self.sampler.transmission.gearbox.pinion_teeth
        self.observers = {kind: Observer(kind, fs, self.n, channels, mesh_order=teeth) for kind in kinds}
        self.baseline, self.baseline_sampler = self._history(baseline, baseline_sampler)
        self.replay = None if dataset is None else _Replay(dataset, split, self)

    def _history(self, k: int, fields_: dict | None) -> tuple[int, ScenarioSampler | None]:
        from gear_env.data.recipe import BASELINE_FIELDS

        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0:
            raise ValueError(f"baseline = {k!r} must be an integer >= 0 (healthy windows of the machine's history)")
        if fields_ is not None and not isinstance(fields_, dict):
            raise ValueError(f"baseline_sampler = {fields_!r} must be a dict of ScenarioSampler fields")
        if not k:
            if fields_:
                raise ValueError("baseline_sampler applies with baseline = k > 0 only")
            return 0, None
        if len(self.observers) != 1:
            raise ValueError(f"baseline = {k} needs one observation kind; got {list(self.observers) or None}")
        unknown = sorted(set(fields_ or {}) - set(BASELINE_FIELDS))
        if unknown:
            raise ValueError(f"baseline_sampler: {unknown} cannot differ from the current window's (the machine is "
                             f"shared); allowed: {', '.join(BASELINE_FIELDS)}")
        history = to_dict(self.sampler) | (fields_ or {}) | {"fault_probability": 0.0}
        return int(k), from_dict(ScenarioSampler, history, "baseline_sampler")

    @property
    def observation_space(self) -> spaces.Space:
        if len(self.observers) == 1:
            space = next(iter(self.observers.values())).space
            if not self.baseline:
                return space
            # Stacked along the first axis: k images are one image of k x its channels (SB3's CNNs take it),
            # k vectors one vector.
            history = spaces.Box(low=np.concatenate([space.low] * self.baseline),
                                 high=np.concatenate([space.high] * self.baseline), dtype=space.dtype)
            return spaces.Dict({"window": space, "baseline": history})
        return spaces.Dict({k: o.space for k, o in self.observers.items()})

    def observe(self, windows: np.ndarray, tachos: list[np.ndarray]) -> list[Any]:
        """Observations of windows (B, channels, n) with their tachometer times (relative to each window)."""
        per_kind = {k: o(windows, tachos) for k, o in self.observers.items()}
        if len(per_kind) == 1:
            return list(next(iter(per_kind.values())))
        return [{k: v[b] for k, v in per_kind.items()} for b in range(len(windows))]

    def with_history(self, current: list[Any], history: list[Any]) -> list[Any]:
        """Observations of B current windows beside their machines' B x k baseline observations (in order)."""
        k = self.baseline
        return [{"window": c, "baseline": np.concatenate(history[b * k:(b + 1) * k])} for b, c in enumerate(current)]

    def histories(self, scenarios: list[Scenario], rngs: list[np.random.Generator]) -> list[Scenario]:
        """k healthy scenarios of each scenario's machine, drawn from its generator."""
        return [self.baseline_sampler.sample(rng, Machine(s.transmission, s.errors, s.sensor.path))
                for s, rng in zip(scenarios, rngs, strict=True) for _ in range(self.baseline)]

    def reward(self, truth: int, action: int) -> float:
        return -float(self.costs[truth, action])

    def scenarios(self, options: dict | None, rngs: list[np.random.Generator], duration_s: float) -> list:
        """One scenario per generator for ``reset(options=...)``, checked against the observation space.

        Options: ``"sampler"`` (ScenarioSampler fields to change for this episode) or ``"scenario"`` (a
        Scenario to run). The recorded channels and the sample rate set the observation space, and the
        episode needs ``duration_s`` of signal: an option that would change them is refused (make another
        env instead). Replay mode serves stored episodes (see ``replay_pick``).
        """
        options = self.check_options(options)
        if "scenario" in options:
            s = options["scenario"]
            if not isinstance(s, Scenario):
                raise ValueError(f"reset options['scenario'] = {s!r} must be a Scenario")
            self._check(s.sensor.channels, s.sensor.sample_rate_Hz, s.duration_s, duration_s, "['scenario']")
            return [s] * len(rngs)
        sampler = self.sampler
        if "sampler" in options:
            if not isinstance(options["sampler"], dict):
                raise ValueError(f"reset options['sampler'] = {options['sampler']!r} must be a dict of "
                                 "ScenarioSampler fields")
            unknown = set(options["sampler"]) - {f.name for f in fields(ScenarioSampler)}
            if unknown:
                raise ValueError(f"reset options['sampler']: unknown ScenarioSampler fields {sorted(unknown)}")
            sampler = replace(self.sampler, **options["sampler"])
            self._check(sampler.channels, sampler.sample_rate_Hz, sampler.duration_s, self.window_s, "['sampler']")
        drawn = [sampler.sample(rng) for rng in rngs]
        # The active env records more than one window: only then is the scenario rebuilt (and re-checked).
        return drawn if duration_s == sampler.duration_s else [replace(s, duration_s=duration_s) for s in drawn]

    def check_options(self, options: dict | None) -> dict:
        """``options`` (None: none) if its keys are known and the mode takes them: simulation takes
        ``"sampler"`` and ``"scenario"``, replay only ``"episode"``."""
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"reset options = {options!r} must be a dict")
        for key in options:
            if key not in ("sampler", "scenario", "episode"):
                raise ValueError(f"reset options: unknown key {key!r}; allowed: 'sampler' (dict of ScenarioSampler "
                                 "fields to change), 'scenario' (a Scenario to run), 'episode' (in replay mode, "
                                 "the index of a stored episode)")
        if self.replay is None and "episode" in options:
            raise ValueError("reset options['episode'] picks a stored episode: it applies to replay mode only "
                             "(make the env with dataset=)")
        if self.replay is not None and set(options) - {"episode"}:
            raise ValueError(f"reset options = {options!r}: replay mode serves the dataset's stored episodes and "
                             "takes no options but 'episode' (make an env without dataset= to simulate)")
        return options

    def replay_pick(self, options: dict | None, rng: np.random.Generator) -> int:
        """The stored episode a replay-mode reset serves: ``options={"episode": i}`` picks stored episode i (0 to
        the split's size - 1), as when an agent is scored on every episode once; without it, one drawn with
        ``rng``."""
        options = self.check_options(options)
        n = len(self.replay)
        if "episode" not in options:
            return int(rng.integers(n))
        i = options["episode"]
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < n:
            raise ValueError(f"reset options['episode'] = {i!r} must be an int from 0 to {n - 1} (the replayed "
                             f"split holds {n} episodes)")
        return int(i)

    def _check(self, channels, rate_Hz: float, available_s: float, needed_s: float, where: str) -> None:
        env = self.sampler
        if len(channels) != len(env.channels):
            raise ValueError(f"reset options{where}: channels = {tuple(channels)!r} would change the observation "
                             f"space, made for {len(env.channels)} channel(s) {tuple(env.channels)!r}; make an env "
                             "with those channels")
        if rate_Hz != env.sample_rate_Hz:
            raise ValueError(f"reset options{where}: sample_rate_Hz = {rate_Hz!r} differs from the env's "
                             f"{env.sample_rate_Hz!r} Hz, for which its observations are computed; make an env at "
                             "that rate")
        if available_s < needed_s - 1e-12:
            raise ValueError(f"reset options{where}: duration_s = {available_s!r} is shorter than the episode's "
                             f"{needed_s!r} s")


class OwnEpisodeLimit:
    """Gives ``env.spec.max_episode_steps`` the env's own limit, ``self.episode_steps``.

    ``gym.make`` wraps an env in a ``TimeLimit`` of the registered ``max_episode_steps`` whatever the
    arguments, which would cap every budget but one; so the ids register none, each env ends its own
    episodes, and the spec that ``gym.make`` hands the env is stored with the env's own limit.
    """

    episode_steps: int

    @property
    def spec(self):
        return getattr(self, "_spec", None)

    @spec.setter
    def spec(self, value) -> None:
        self._spec = None if value is None else replace(value, max_episode_steps=self.episode_steps)


def fresh(observation: Any) -> Any:
    """A copy of an observation: an env never hands out data it keeps (the checkers test this)."""
    if isinstance(observation, dict):
        return {k: np.array(v) for k, v in observation.items()}
    return np.array(observation)


def _sampler(sampler: ScenarioSampler | dict | None) -> ScenarioSampler:
    if isinstance(sampler, ScenarioSampler):
        return sampler
    base = {"duration_s": 0.5, "solver": {"method": "exact", "warmup_s": 0.05}}
    if sampler is not None and not isinstance(sampler, dict):
        raise ValueError(f"sampler = {sampler!r} must be a ScenarioSampler or a dict of its fields")
    return from_dict(ScenarioSampler, base | (sampler or {}), "ScenarioSampler")


def window_tacho(tacho_times_s: np.ndarray, start_s: float, n: int, fs_Hz: float) -> np.ndarray:
    """Pulses within the window of ``n`` samples from ``start_s``, relative to its start: from its first sample
    to its last, (n - 1) / fs (a pulse between the last sample and the next window lies outside both)."""
    t = tacho_times_s - start_s
    return t[(t >= 0) & (t <= (n - 1) / fs_Hz)]


class _Replay:
    """Episodes from a built dataset: every stored sample's observation, computed once at construction."""

    def __init__(self, path: str, split: str, diagnosis: Diagnosis):
        data = DatasetSplit(path, split)
        manifest = data.store.manifest
        fs = diagnosis.sampler.sample_rate_Hz
        if manifest["sample_rate_Hz"] != fs or manifest["duration_s"] < diagnosis.window_s:
            raise ValueError(f"dataset = {path!r} has {manifest['duration_s']} s at {manifest['sample_rate_Hz']} Hz; "
                             f"the env needs {diagnosis.window_s} s windows at {fs} Hz")
        signals = data.signals[:][..., : diagnosis.n].astype(np.float64)
        tachos = [window_tacho(data.tacho(i), 0.0, diagnosis.n, fs) for i in range(len(data))]
        observations = diagnosis.observe(signals, tachos)
        served = np.arange(len(data))
        if diagnosis.baseline:  # the later windows, each beside its machine's first k baseline windows
            served, history = data.histories(diagnosis.baseline)
            observations = diagnosis.with_history([observations[i] for i in served],
                                                  [observations[i] for i in history.ravel()])
        self.observations = observations
        self.scenarios = [data.scenario(int(i)) for i in served]
        self.windows = signals[served]
        self.diagnosis = diagnosis
        self._infos: dict[int, dict] = {}

    def __len__(self) -> int:
        return len(self.scenarios)

    def episode(self, i: int, base_info) -> dict:
        """Stored sample i as an episode; its info is built once (bounded: one per stored sample)."""
        if i not in self._infos:
            self._infos[i] = base_info(self.diagnosis, self.scenarios[i])
        return {"scenario": self.scenarios[i], "observation": self.observations[i], "window": self.windows[i],
                "info": self._infos[i]}


def render_window(window: np.ndarray, fs_Hz: float, title: str) -> np.ndarray:
    """RGB image (H, W, 3) of a window's first channel and its STFT."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gear_env.features import STFT

    fig, axes = plt.subplots(2, 1, figsize=(6, 5))
    t = np.arange(window.shape[-1]) / fs_Hz
    axes[0].plot(t, window[0], lw=0.5)
    axes[0].set(xlabel="time [s]", ylabel="acceleration [m/s^2]", title=title)
    feat = STFT(fs_Hz=fs_Hz, window_length=256, hop=32, band_Hz=(0.0, min(8000.0, fs_Hz / 2)))(window[0])
    axes[1].imshow(feat.values, origin="lower", aspect="auto", extent=feat.extent(), vmin=feat.values.max() - 60)
    axes[1].set(xlabel="time [s]", ylabel="frequency [Hz]")
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


RENDER_MODES = ["rgb_array", "human"] if os.name == "nt" or os.environ.get("DISPLAY") else ["rgb_array"]
"""The render modes: ``"human"`` only where a display exists (DISPLAY set when the package is imported),
so a headless machine refuses it when the env is made instead of warning at every frame."""


def check_render_mode(render_mode: str | None) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        hint = "" if render_mode != "human" else " ('human' needs a display: DISPLAY is unset)"
        raise ValueError(f"render_mode = {render_mode!r} must be None or one of {RENDER_MODES}{hint}")


def show(image: np.ndarray) -> None:
    """Display an image with matplotlib (render_mode="human", offered only with a display)."""
    import matplotlib.pyplot as plt

    plt.imshow(image)
    plt.axis("off")
    plt.pause(0.001)
