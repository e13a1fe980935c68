"""GearDiagnosis-v0: one measurement window per episode, one decision."""

from __future__ import annotations

import collections
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from gear_env.envs.common import (
    RENDER_MODES,
    Diagnosis,
    OwnEpisodeLimit,
    base_info,
    check_render_mode,
    fresh,
    render_window,
    show,
    window_tacho,
)
from gear_env.sampler import ScenarioSampler
from gear_env.simulation import simulate_batch

__all__ = ["GearDiagnosisEnv", "GearDiagnosisVectorEnv"]


LOOKAHEAD = 4
"""Episodes a plain ``reset()`` (no seed, no options) of the single env simulates as one batch, so that its
kernels run on every thread rather than one; the next plain resets take the others. 4 gave 1.35-1.54x the
episodes/s of one at a time on 2 cores (docs/performance.md); the native vector env gains 1.1-1.2x more from 4
to 8 per batch, which would leave twice the simulations unused where a run reseeds or stops."""


def _episodes(diag: Diagnosis, rngs: list[np.random.Generator], options: dict | None) -> list[dict[str, Any]]:
    """Draw one episode per generator: simulated in one batch, or replayed from the dataset."""
    if diag.replay is not None:
        return [diag.replay.episode(diag.replay_pick(options, rng), base_info) for rng in rngs]
    return _simulated(diag, *_drawn(diag, rngs, options))


def _drawn(diag: Diagnosis, rngs: list[np.random.Generator], options: dict | None) -> tuple[list, list]:
    """One scenario per generator, then its machine's history (if any) from the same generator."""
    scenarios = diag.scenarios(options, rngs, diag.window_s)
    return scenarios, diag.histories(scenarios, rngs) if diag.baseline else []


def _simulated(diag: Diagnosis, scenarios: list, history: list) -> list[dict[str, Any]]:
    """The episodes of drawn scenarios and their histories, simulated in one batch."""
    responses = simulate_batch(scenarios + history)  # one batch: the windows and their machines' histories
    windows = np.stack([r.acceleration[:, : diag.n] for r in responses])
    tachos = [window_tacho(r.tacho_times_s, 0.0, diag.n, diag.sampler.sample_rate_Hz) for r in responses]
    observations = diag.observe(windows, tachos)
    b = len(scenarios)
    if diag.baseline:
        observations = diag.with_history(observations[:b], observations[b:])
    return [{"scenario": s, "observation": o, "window": w, "info": base_info(diag, s)}
            for s, o, w in zip(scenarios, observations, windows[:b], strict=True)]


def _info(diag: Diagnosis, episode: dict[str, Any], action: int | None = None) -> dict[str, Any]:
    info = dict(episode["info"])
    if action is not None:
        info["declared"] = int(action)
        info["correct"] = bool(int(action) == info["true_class"])
    return info


class GearDiagnosisEnv(OwnEpisodeLimit, gym.Env):
    """
    ## Description

    A gearbox runs under a load drawn at random (constant, cyclic, random, digging, ramps ...) at
    0.3-1 of its stage's rated torque, healthy or with a local tooth fault (crack, spall, breakage;
    wear where the sampler's ``fault_kinds`` ask for it), simulated with the 8-DOF model of Chaari
    et al. (2012) on the calibrated realistic task. The agent sees one measurement window of the bearing
    acceleration, as a time-frequency map or a spectrum, and declares whether the gearbox is
    faulty (or which fault it has). Load fluctuations put sidebands in the spectrum that look
    like a fault: telling the two apart is the task.

    ## Action Space

    `Discrete(k)`: the declared class. `classes="binary"`: 0 healthy, 1 faulty;
    `classes="fault_type"`: 0 healthy, 1 crack, 2 spall, 3 breakage, 4 wear (the binary class of a
    worn gearbox is healthy: wear is its own label, ``info["worn"]``).

    ## Observation Space

    One window (default 0.5 s at 20 kHz, channel y1), as `observation`:
    `"swvd"`, `"stft"` or `"order_swvd"` (the SWVD of the order-tracked window, orders 0-320 over
    its first revolutions): uint8 image `(channels, 64, 64)` in [0, 255] (channel-first;
    normalized log magnitude, see `gear_env.envs.observation`); `"spectrum"`, `"envelope"`,
    `"order"`: float32 vector in [-5, 5]; `"indicators"`: the 10 condition indicators of the
    pinion's synchronous average as log10, float32 in [-5, 5]. A list of kinds gives a `Dict` of
    them.

    ## Rewards

    Minus the cost of the decision, `costs[true, declared]`; by default 0 when right, 5 for a
    missed fault (faulty declared healthy), 1 for a false alarm or a wrong fault type.

    ## Starting State

    `reset` draws a scenario from the `ScenarioSampler` with `self.np_random` (or one of the
    stored samples in replay mode) and simulates the window. A reset without a seed or options
    draws the next `LOOKAHEAD` (4) episodes one after another and simulates them as one batch (on
    every kernel thread); the next such resets take them while `self.np_random` stands where each
    one's draw began, so the episodes are those of one draw per reset.

    ## Episode End

    The episode terminates after the decision (one step). `info` holds the scenario's labels
    (`true_class`, `faulty`, `fault_type`, `severity`, `load_family`, ...), its full JSON, and
    after the step `declared` and `correct`.

    ## Arguments

    - `observation`: a kind or a list of kinds (above). Default `"swvd"`.
    - `classes`: `"binary"` (default) or `"fault_type"`.
    - `costs`: (k, k) cost matrix, rows the truth, columns the decision.
    - `sampler`: a `ScenarioSampler` or a dict of its fields (default 0.5 s windows, all
      loads and faults, the exact solver). `reset(options={"sampler": {...}})`
      changes fields for one episode; `options={"scenario": Scenario(...)}` runs a given one.
    - `dataset`, `split`: replay mode: episodes are the stored samples of a built dataset
      (it must store signals); observations are computed once, at construction. Each reset draws
      one; `reset(options={"episode": i})` replays stored episode i instead (the only option replay
      takes), so that an agent can be scored on every episode once.
    - `baseline`: k > 0 gives the machine's history: the observation is a `Dict` with `"window"` (the
      current window's observation) and `"baseline"` (k healthy windows of the same machine: its gear
      stage, errors and sensor path, at loads of its own, stacked along the first axis: an image of k times
      the channels, or a vector k times as long). One observation
      kind only. In replay mode the dataset must be one of machines (a `[machines]` recipe): episodes are
      its later windows, each with its machine's first k stored baseline windows.
    - `baseline_sampler`: sampler fields of the history's windows (their loads and noise; default the
      sampler's); the history is always healthy.
    - `render_mode`: `"rgb_array"` (the window and its STFT) or `"human"`.

    ## Version History

    - v0: initial version (unreleased; it simulated with Newmark at `max_frequency_error = 3e-4`
      until the exact solver replaced it, which changed the observations for a given seed).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}
    episode_steps = 1

    def __init__(self, observation: str | list[str] = "swvd", classes: str = "binary", costs=None,
                 sampler: ScenarioSampler | dict | None = None, dataset: str | None = None, split: str = "train",
                 baseline: int = 0, baseline_sampler: dict | None = None, render_mode: str | None = None):
        check_render_mode(render_mode)
        self.diagnosis = Diagnosis(observation, classes, costs, sampler, dataset, split, baseline, baseline_sampler)
        self.observation_space = self.diagnosis.observation_space
        self.action_space = spaces.Discrete(len(self.diagnosis.classes))
        self.render_mode = render_mode
        self._episode: dict[str, Any] | None = None
        # Episodes simulated ahead, each with the generator's state before and after its draw.
        self._ahead: collections.deque[tuple[dict, dict, dict[str, Any]]] = collections.deque()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        plain = seed is None and options is None and self.diagnosis.replay is None
        episode = self._take_ahead() if plain else None
        if episode is None:
            self._ahead.clear()
            episode = self._look_ahead() if plain else _episodes(self.diagnosis, [self.np_random], options)[0]
        self._episode = episode
        self._ended = False
        return fresh(self._episode["observation"]), _info(self.diagnosis, self._episode)

    def _look_ahead(self) -> dict[str, Any]:
        """Draw ``LOOKAHEAD`` episodes one after another, as that many resets would, and simulate them in one
        batch; the generator is left where the first one's draw left it, and the others wait in ``_ahead``."""
        rng, scenarios, history, states = self.np_random, [], [], []
        for _ in range(LOOKAHEAD):
            before = rng.bit_generator.state
            drawn, its_history = _drawn(self.diagnosis, [rng], None)
            scenarios += drawn
            history += its_history
            states.append((before, rng.bit_generator.state))
        rng.bit_generator.state = states[0][1]  # before simulating: a reset that fails has drawn one episode
        episodes = _simulated(self.diagnosis, scenarios, history)
        self._ahead.extend((before, after, e) for (before, after), e in zip(states[1:], episodes[1:], strict=True))
        return episodes[0]

    def _take_ahead(self) -> dict[str, Any] | None:
        """The next episode simulated ahead, if the generator stands where drawing it began (nothing else drew
        from ``np_random`` or reseeded it since), with the generator moved past its draw; else None."""
        # The states are dicts of ints (PCG64) or of arrays (MT19937): compared exactly, arrays included.
        if not self._ahead or not data_equivalence(self.np_random.bit_generator.state, self._ahead[0][0], exact=True):
            return None
        _, after, episode = self._ahead.popleft()
        self.np_random.bit_generator.state = after
        return episode

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (its decision was made): call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action = {action!r} is not in {self.action_space}")
        self._ended = True
        info = _info(self.diagnosis, self._episode, int(action))
        reward = self.diagnosis.reward(info["true_class"], int(action))
        return fresh(self._episode["observation"]), reward, True, False, info

    def render(self):
        if self.render_mode is None or self._episode is None:
            return None
        labels = self._episode["info"]
        image = render_window(self._episode["window"], self.diagnosis.sampler.sample_rate_Hz,
                              f"{labels['fault_type']} gearbox, {labels['load_family']} load")
        if self.render_mode == "human":
            show(image)
            return None
        return image


class GearDiagnosisVectorEnv(VectorEnv):
    """`GearDiagnosis-v0` for `num_envs` episodes at once: every reset simulates all of them in
    one batched kernel call. Autoreset is `NEXT_STEP` (the step after an episode's end returns
    the first observation of the next, with reward 0). Sub-environment i is seeded with
    `seed + i`, like `SyncVectorEnv`, so both give the same observations (see the single env
    for the arguments; every episode ends in one step, terminated, never truncated)."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} must be an integer >= 1")
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode = {render_mode!r} must be None or 'rgb_array'")
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.diagnosis = Diagnosis(**kwargs)
        self.single_observation_space = self.diagnosis.observation_space
        self.single_action_space = spaces.Discrete(len(self.diagnosis.classes))
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._episodes: list[dict[str, Any]] = []
        self._done = np.zeros(num_envs, dtype=bool)

    def _observations(self) -> Any:
        out = create_empty_array(self.single_observation_space, self.num_envs)
        return concatenate(self.single_observation_space, [e["observation"] for e in self._episodes], out)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or self._rngs is None:
            self._rngs = [seeding.np_random(None if seed is None else seed + i)[0] for i in range(self.num_envs)]
        self._episodes = _episodes(self.diagnosis, self._rngs, options)
        self._done[:] = False
        infos: dict[str, Any] = {}
        for i, e in enumerate(self._episodes):
            infos = self._add_info(infos, _info(self.diagnosis, e), i)
        return self._observations(), infos

    def step(self, actions):
        if self._rngs is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions has shape {actions.shape}; this vector env takes one action per "
                             f"sub-environment, shape ({self.num_envs},)")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        restart = np.flatnonzero(self._done)
        if restart.size:  # NEXT_STEP autoreset: these envs start their next episode now
            fresh = _episodes(self.diagnosis, [self._rngs[i] for i in restart], None)
            for i, e in zip(restart, fresh, strict=True):
                self._episodes[i] = e
        for i in range(self.num_envs):
            if i in restart:
                infos = self._add_info(infos, _info(self.diagnosis, self._episodes[i]), i)
                continue
            if not self.single_action_space.contains(actions[i]):
                raise ValueError(f"actions[{i}] = {actions[i]!r} is not in {self.single_action_space}")
            info = _info(self.diagnosis, self._episodes[i], int(actions[i]))
            rewards[i] = self.diagnosis.reward(info["true_class"], int(actions[i]))
            terminated[i] = True
            infos = self._add_info(infos, info, i)
        self._done = terminated
        return self._observations(), rewards, terminated, np.zeros(self.num_envs, dtype=bool), infos

    def render(self):
        if self.render_mode is None or not self._episodes:
            return None
        fs = self.diagnosis.sampler.sample_rate_Hz
        return [render_window(e["window"], fs, e["scenario"].labels["fault_type"]) for e in self._episodes]
