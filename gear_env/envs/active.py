"""GearActiveDiagnosis-v0: look again (at a cost) or decide."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gear_env.envs.common import (
    RENDER_MODES,
    Diagnosis,
    OwnEpisodeLimit,
    base_info,
    check_render_mode,
    render_window,
    show,
    window_tacho,
)
from gear_env.envs.observation import OBSERVATION_KINDS, Observer
from gear_env.envs.posterior import Posterior
from gear_env.sampler import Machine, ScenarioSampler
from gear_env.simulation import simulate_batch

__all__ = ["GearActiveDiagnosisEnv"]

DEFAULT_MAX_WINDOWS = 4
MAX_WINDOWS = 64
"""The largest budget: 64 windows of the default 0.5 s are 32 s of signal per episode."""
MAX_LOADS = 8
"""The most load levels an episode records its machine at."""


class GearActiveDiagnosisEnv(OwnEpisodeLimit, gym.Env):
    """
    ## Description

    Sequential diagnosis of the gearbox of `GearDiagnosis-v0`. The episode's scenario is
    recorded for `max_windows` consecutive windows; the agent starts with the first window
    of the first channel and, each step, either asks for the next window (from any recorded
    channel) at a cost, or declares a class. A good agent looks longer only when the evidence
    is ambiguous. With `loads = L > 1` the machine (its gear stage, errors, sensor path and
    fault) is also recorded at L - 1 other load levels, drawn from the sampler: looking again can
    then look where the evidence differs, not only later.

    ## Action Space

    `Discrete(k + L c)`: 0 .. k-1 declare a class (as in `GearDiagnosis-v0`); k + l c + j asks for
    the next window of load level l (0: the episode's first) on channel j of the sampler's channels.

    ## Observation Space

    `Dict`: `"latest"` the latest window's observation, `"mean"` the running mean over the windows
    seen so far (same space), `"budget"` float32 `(1,)` in [0, 1], the fraction of `max_windows`
    used; with `loads > 1` also `"level"` float32 `(1,)` in [0, 1], the latest window's load level
    over L - 1. A window's observation is one channel's, of the kind chosen by `observation`:
    a feature (shaped as in `GearDiagnosis-v0`), or with `observation="posterior"` the
    float32 `(1,)` log-odds `log P(faulty) - log P(healthy)` that a fixed per-window classifier
    (`classifier`) gives the window, clipped to +-10. Its running mean is the evidence gathered so
    far: a sequential test stops once it is far enough from zero.

    ## Rewards

    `-window_cost` for every window asked for; on the decision, minus its cost
    (`costs[true, declared]`, default 0 right, 5 missed fault, 1 false alarm / wrong type); asking past
    the budget, minus the window's and the worst decision's cost.

    ## Starting State

    A scenario drawn from the sampler with `self.np_random`, simulated for
    `max_windows x window_s` (or, in replay mode, a stored episode drawn with `self.np_random`);
    every window of every channel is observed at reset, and the first window of the first channel
    is shown.

    ## Episode End

    Terminates on a decision, or, undecided, when a window is asked for with the budget spent: that
    step costs `window_cost` plus the worst decision's cost (`costs.max()`), so running out the budget
    never pays better than deciding (`info["undecided"]` is then True). An episode lasts at most
    `max_windows` steps: `env.spec.max_episode_steps` as `gym.make` returns it. `info` as in
    `GearDiagnosis-v0`, plus `windows_used`.

    ## Arguments

    - `observation`: one kind (`"swvd"`, `"stft"`, `"spectrum"`, `"envelope"`, `"order"`,
      `"order_swvd"`, `"indicators"`), or `"posterior"` with `classifier`.
    - `classifier`: `"posterior"` only: the folder of a healthy/faulty model saved by
      `agents/train_classifier.py` or `gear-env benchmark` (`models/<feature>/seed<k>`), trained on
      windows of the env's length and rate (the default sampler takes them from it).
    - `classes`, `costs`, `sampler`, `render_mode`: as in `GearDiagnosis-v0` (the sampler's
      `duration_s` is the window length; its `channels` the channels one can ask for).
      `reset(options=...)` takes the same keys (`"sampler"`, `"scenario"`), validated alike.
    - `max_windows`: the budget (default 4, at most 64), enforced by the env.
    - `window_cost`: cost of each window after the first (default 0.05).
    - `loads`: load levels the machine is recorded at (default 1, at most 8), each for `max_windows`
      windows; the budget counts the windows of every level together.
    - `dataset`, `split`: replay mode: episodes are the stored samples of a built dataset that stores
      signals at least `max_windows x window_s` long; every window is observed once, at construction.
      With `loads > 1`, a dataset of machines whose later windows share their fault (a recipe's
      `[machines]` with `shared_fault = true` and at least `loads` windows): an episode is a machine,
      its first `loads` later records its load levels.
      Unset sampler fields come from the split's own sampler (its rig, rate and channels), the window
      length from the classifier, else the stored duration / `max_windows`. As in `GearDiagnosis-v0`,
      `reset(options={"episode": i})` replays stored episode i.

    ## Version History

    - v0: initial version (unreleased; it simulated with Newmark at `max_frequency_error = 3e-4`
      until the exact solver replaced it, which changed the observations for a given seed).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(self, observation: str = "swvd", classes: str = "binary", costs=None,
                 sampler: ScenarioSampler | dict | None = None, max_windows: int = DEFAULT_MAX_WINDOWS,
                 window_cost: float = 0.05, classifier: str | Path | None = None, dataset: str | Path | None = None,
                 split: str = "train", loads: int = 1, render_mode: str | None = None):
        if observation != "posterior" and observation not in OBSERVATION_KINDS:
            raise ValueError(f"observation = {observation!r} must be one kind of {OBSERVATION_KINDS} or 'posterior' "
                             "for the active env")
        if (observation == "posterior") != (classifier is not None):
            raise ValueError(f"classifier = {classifier!r}: observation 'posterior' needs a classifier folder, and "
                             f"only it takes one (observation = {observation!r})")
        if (isinstance(max_windows, bool) or not isinstance(max_windows, int)
                or not 1 <= max_windows <= MAX_WINDOWS):
            raise ValueError(f"max_windows = {max_windows!r} must be an integer from 1 to {MAX_WINDOWS}")
        if dataset is None and split != "train":
            raise ValueError(f"split = {split!r} applies to replay mode only: give dataset= too")
        if isinstance(loads, bool) or not isinstance(loads, int) or not 1 <= loads <= MAX_LOADS:
            raise ValueError(f"loads = {loads!r} must be an integer from 1 to {MAX_LOADS}")
        check_render_mode(render_mode)
        posterior = observation == "posterior"
        if posterior and classes != "binary":
            raise ValueError(f"classes = {classes!r}: the posterior observation is a healthy/faulty log-odds; "
                             "use classes='binary'")
        self.diagnosis = Diagnosis(None, classes, costs, _sampler_defaults(sampler, classifier, dataset, split,
                                                                                 max_windows))
        d = self.diagnosis
        self.channels = d.sampler.channels
        fs, teeth = d.sampler.sample_rate_Hz, d.sampler.transmission.gearbox
        self.posterior = Posterior(classifier, d.sampler, d.n) if posterior else None
        self.observer = None if posterior else Observer(observation, fs, d.n, 1, mesh_order=teeth.pinion_teeth)
        one = (self.posterior or self.observer).space
        self.max_windows, self.window_cost, self.render_mode = max_windows, window_cost, render_mode
        self.episode_steps = max_windows
        self.undecided_cost = float(d.costs.max())
        self.loads = loads
        levels = {"level": spaces.Box(0.0, 1.0, (1,), np.float32)} if loads > 1 else {}
        self.observation_space = spaces.Dict({"latest": one, "mean": one,
                                              "budget": spaces.Box(0.0, 1.0, (1,), np.float32)} | levels)
        self.action_space = spaces.Discrete(len(d.classes) + loads * len(self.channels))
        self.replay = None if dataset is None else _ActiveReplay(dataset, split, self)
        d.replay = self.replay  # so that reset options are refused in replay mode, as in GearDiagnosis-v0
        self._looks = None

    @property
    def window_cost(self) -> float:
        """The cost of each window after the first; it may be changed between episodes (a sweep of costs
        over one replayed dataset then observes its windows once)."""
        return self._window_cost

    @window_cost.setter
    def window_cost(self, value: float) -> None:
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
            raise ValueError(f"window_cost = {value!r} must be a finite number >= 0")
        self._window_cost = float(value)

    @property
    def episode_looks(self) -> list[np.ndarray]:
        """Every window's observation of the episode since ``reset``, per load level: (max_windows, channels,
        *one window's) each, what the actions can ask for (rules are scored on the same episodes with it)."""
        if self._looks is None:
            raise RuntimeError("call reset() before reading episode_looks")
        return [looks.copy() for looks in self._looks]

    def looks(self, acceleration: np.ndarray, tacho_times_s: np.ndarray) -> np.ndarray:
        """Every window's observation of a record (channels, samples): (max_windows, channels, *one window's)."""
        d, w = self.diagnosis, self.max_windows
        if self.posterior is not None:
            return self.posterior(acceleration, tacho_times_s, w)
        fs, c = d.sampler.sample_rate_Hz, acceleration.shape[0]
        windows = acceleration[:, : w * d.n].reshape(c, w, d.n).transpose(1, 0, 2).reshape(w * c, 1, d.n)
        tachos = [window_tacho(tacho_times_s, i * d.n / fs, d.n, fs) for i in range(w) for _ in range(c)]
        out = self.observer(np.ascontiguousarray(windows), tachos)
        return out.reshape(w, c, *out.shape[1:])

    def _observation(self) -> dict[str, np.ndarray]:
        dtype = self.observation_space["mean"].dtype
        mean = np.mean(self._seen, axis=0)
        if dtype == np.uint8:
            mean = np.round(mean)
        level = {"level": np.array([self._level / (self.loads - 1)], dtype=np.float32)} if self.loads > 1 else {}
        return {"latest": self._seen[-1].copy(), "mean": mean.astype(dtype),
                "budget": np.array([len(self._seen) / self.max_windows], dtype=np.float32)} | level

    def _info(self, action: int | None = None) -> dict[str, Any]:
        info = dict(self._base_info) | {"windows_used": len(self._seen)}
        if self.loads > 1:
            info["load_level"] = self._level
        if action is not None and action < len(self.diagnosis.classes):
            info["declared"], info["correct"] = int(action), bool(action == info["true_class"])
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        d = self.diagnosis
        if self.replay is not None:
            self._index = d.replay_pick(options, self.np_random)
            looks, self._base_info = self.replay.episode(self._index)
            self._looks = list(looks)
            self._acceleration = None  # read from the dataset only to render
        else:
            (scenario,) = d.scenarios(options, [self.np_random], self.max_windows * d.window_s)
            records = simulate_batch([scenario, *self._levels(scenario)])
            self._looks = [self.looks(r.acceleration, r.tacho_times_s) for r in records]
            self._base_info = base_info(d, scenario)
            self._acceleration = [r.acceleration for r in records]
        self._seen = [self._looks[0][0, 0]]
        self._next = np.zeros(self.loads, dtype=int)
        self._next[0] = 1
        self._channel = self._level = 0
        self._ended = False
        return self._observation(), self._info()

    def step(self, action):
        if self._looks is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (decided, or its window budget spent): call reset() before "
                               "step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action = {action!r} is not in {self.action_space}")
        action = int(action)
        k = len(self.diagnosis.classes)
        if action < k:
            self._ended = True
            info = self._info(action)
            return self._observation(), self.diagnosis.reward(info["true_class"], action), True, False, info
        if len(self._seen) >= self.max_windows:  # the env's own budget: none is left, the episode ends undecided
            self._ended = True
            info = self._info() | {"undecided": True}
            return self._observation(), -self.window_cost - self.undecided_cost, True, False, info
        self._level, self._channel = divmod(action - k, len(self.channels))
        self._seen.append(self._looks[self._level][self._next[self._level], self._channel])
        self._next[self._level] += 1
        return self._observation(), -self.window_cost, False, False, self._info()

    def _levels(self, scenario) -> list:
        """The episode's other load levels: the same machine and fault under loads drawn from the sampler (after
        the episode's own scenario, so that ``loads = 1`` draws exactly what it always did)."""
        machine = Machine(scenario.transmission, scenario.errors, scenario.sensor.path)
        return [replace(self.diagnosis.sampler.sample(self.np_random, machine), fault=scenario.fault,
                        duration_s=scenario.duration_s) for _ in range(self.loads - 1)]

    def render(self):
        if self.render_mode is None or self._looks is None:
            return None
        if self._acceleration is None:
            self._acceleration = self.replay.signals(self._index)
        n = self.diagnosis.n
        start = (self._next[self._level] - 1) * n
        window = self._acceleration[self._level][self._channel: self._channel + 1, start: start + n]
        level = f", load level {self._level}" if self.loads > 1 else ""
        image = render_window(window, self.diagnosis.sampler.sample_rate_Hz,
                              f"window {len(self._seen)}/{self.max_windows}, channel {self.channels[self._channel]}"
                              f"{level}")
        if self.render_mode == "human":
            show(image)
            return None
        return image


def _sampler_defaults(sampler: ScenarioSampler | dict | None, classifier, dataset, split: str, max_windows: int,
                      ) -> ScenarioSampler | dict | None:
    """The sampler with its unset fields filled: the window length and rate from the classifier; in replay mode
    everything else from the replayed split's own sampler (its rig, rate and channels), and without a classifier
    windows of its episodes' duration / max_windows."""
    if isinstance(sampler, ScenarioSampler) or (classifier is None and dataset is None):
        return sampler
    if sampler is not None and not isinstance(sampler, dict):
        raise ValueError(f"sampler = {sampler!r} must be a ScenarioSampler or a dict of its fields")
    given = dict(sampler or {})
    if classifier is not None:
        from gear_env.learn.saved import load_record

        signal = load_record(classifier)["signal"]  # its weights are loaded once, by Posterior
        given = {"duration_s": signal["window_samples"] / signal["sample_rate_Hz"],
                 "sample_rate_Hz": signal["sample_rate_Hz"]} | given
    if dataset is not None:
        from gear_env.data.read import DatasetSplit
        from gear_env.data.recipe import parse_recipe
        from gear_env.serialize import to_dict

        manifest = DatasetSplit(dataset, split).store.manifest
        stored = parse_recipe(manifest["recipe_text"], f"{dataset}'s recipe").splits[split].sampler
        given = to_dict(stored) | {"duration_s": stored.duration_s / max_windows} | given
    return given


class _ActiveReplay:
    """Episodes from a built dataset that stores signals: every window of every stored sample observed once.
    An episode is one stored sample, or with ``loads > 1`` one machine, its first ``loads`` later records
    (one per load level)."""

    def __init__(self, path: str | Path, split: str, env: GearActiveDiagnosisEnv):
        from gear_env.data.read import DatasetSplit, machine_windows

        d = env.diagnosis
        self.data = DatasetSplit(path, split)
        manifest = self.data.store.manifest
        need = env.max_windows * d.window_s
        fs = d.sampler.sample_rate_Hz
        if (manifest["sample_rate_Hz"] != fs or tuple(manifest["channels"]) != tuple(env.channels)
                or manifest["duration_s"] < need - 1e-12):
            raise ValueError(f"dataset = {str(path)!r} stores {manifest['duration_s']} s at "
                             f"{manifest['sample_rate_Hz']} Hz on channels {list(manifest['channels'])}; the env "
                             f"needs {env.max_windows} windows of {d.window_s:g} s ({need:g} s) at {fs} Hz on "
                             f"{list(env.channels)}")
        # Each episode's stored records, one per load level.
        if env.loads == 1:
            self.records = [[i] for i in range(len(self.data))]
        else:
            machines = manifest.get("machines") or {}
            if not machines.get("shared_fault") or machines["windows"] < env.loads:
                have = (f"machines of {machines['windows']} later windows, shared_fault = "
                        f"{str(machines.get('shared_fault', False)).lower()}" if machines else "no machines")
                raise ValueError(f"loads = {env.loads} in replay mode needs a dataset of machines whose later "
                                 f"windows share their fault, at least {env.loads} per machine ([machines] "
                                 f"shared_fault = true); {str(path)!r} has {have}")
            self.records = [list(later[: env.loads]) for _, later in machine_windows(self.data.labels()).values()]
        signals = self.data.signals  # raises if the dataset stores none
        needed, looks = {j for levels in self.records for j in levels}, {}
        for start in range(0, len(self.data), 64):  # block by block: one read per stored chunk, bounded memory
            block = np.asarray(signals[start: start + 64], dtype=np.float64)
            looks |= {start + j: env.looks(x, self.data.tacho(start + j)) for j, x in enumerate(block)
                      if start + j in needed}
        # Per episode, every window's observation: (load levels, max_windows, channels, *one window's).
        self.looks = [np.stack([looks[j] for j in levels]) for levels in self.records]
        self.infos = [base_info(d, self.data.scenario(levels[0])) for levels in self.records]

    def __len__(self) -> int:
        return len(self.looks)

    def episode(self, i: int) -> tuple[np.ndarray, dict[str, Any]]:
        return self.looks[i], self.infos[i]

    def signals(self, i: int) -> list[np.ndarray]:
        """Episode i's stored records, one per load level."""
        return [np.asarray(self.data.signals[j], dtype=np.float64) for j in self.records[i]]
