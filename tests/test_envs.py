"""Gymnasium environments: both checkers, determinism, vector = sync, replay, SB3 smoke, errors, memory."""

import hashlib
import platform
import subprocess
import sys
import tracemalloc
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env  # noqa: F401 - registers the envs
from gear_env import Scenario, SolverSettings, simulate
from gear_env.data import build_dataset
from gear_env.data.read import DatasetSplit
from gear_env.envs import OBSERVATION_KINDS, REWARD_THRESHOLD, register_envs

FAST = {"duration_s": 0.25}  # short windows keep the tests quick; the default is 0.5 s
IDS = ("GearDiagnosis-v0", "GearActiveDiagnosis-v0")
QUICK = Path(__file__).resolve().parents[1] / "datasets" / "quick.toml"


def make(env_id, **kwargs):
    return gym.make(f"gear_env:{env_id}", sampler=FAST, **kwargs)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("observation", OBSERVATION_KINDS)
def test_both_checkers_pass_without_a_warning(env_id, observation):
    """Exactly what ``gym.make`` returns, the render check on (every render mode the env offers on this
    machine, each through ``gym.make(spec, render_mode=...)``; CI is headless), warnings as errors."""
    env = make(env_id, observation=observation)
    assert type(env).__name__ == env_id.replace("-v0", "Env")  # no wrapper: the env ends its own episodes
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning is whitelisted
        gym_check_env(env)
        sb3_check_env(env, warn=True)
    env.close()


def test_dict_observation_passes_both_checkers():
    env = make("GearDiagnosis-v0", observation=["swvd", "spectrum", "order"])
    assert isinstance(env.observation_space, gym.spaces.Dict)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env)
        sb3_check_env(env, warn=True)


def test_registration_is_idempotent_and_versioned():
    register_envs()
    register_envs()
    for env_id in IDS:
        spec = gym.spec(env_id)
        # The envs end their own episodes and enforce reset-then-step: gym.make adds no wrapper.
        assert spec.version == 0 and spec.max_episode_steps is None and not spec.order_enforce
        assert spec.disable_env_checker
    assert gym.spec("GearDiagnosis-v0").vector_entry_point == "gear_env.envs:GearDiagnosisVectorEnv"


def rollout(env, seed, steps=6):
    out = []
    obs, info = env.reset(seed=seed)
    out.append((obs, None, info))
    for k in range(steps):
        action = k % env.action_space.n
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, info))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, None, info))
    return out


def digest(trace) -> str:
    h = hashlib.sha256()
    for obs, reward, info in trace:
        parts = obs.values() if isinstance(obs, dict) else [obs]
        for p in parts:
            h.update(np.ascontiguousarray(p).tobytes())
        h.update(repr((reward, sorted(info.items()))).encode())
    return h.hexdigest()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout_in_this_and_another_process(env_id):
    a, b = (digest(rollout(make(env_id, observation="spectrum"), seed=11)) for _ in range(2))
    assert a == b
    assert digest(rollout(make(env_id, observation="spectrum"), seed=12)) != a
    script = (f"import gymnasium as gym, gear_env, tests.test_envs as t; "
              f"print(t.digest(t.rollout(t.make('{env_id}', observation='spectrum'), seed=11)))")
    root = Path(__file__).resolve().parents[1]
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, cwd=root)
    assert child.stdout.strip() == a


def test_async_vector_env_runs_after_a_simulation_in_the_parent():
    """gymnasium's AsyncVectorEnv forks (multiprocessing's default on Linux); numba's GNU OpenMP pool aborted
    every child once a kernel had run in the parent. On TBB (``gear_env.threading_layer``) the children run
    and give what the sync vector env gives."""
    import numba

    simulate(Scenario(duration_s=0.01, solver=SolverSettings(warmup_s=0.005)))
    if sys.platform == "linux" and platform.machine() == "x86_64":  # where the tbb wheel is a dependency
        assert numba.threading_layer() == "tbb"
    kwargs = dict(num_envs=2, sampler=FAST, observation="spectrum")
    envs = {mode: gym.make_vec("gear_env:GearDiagnosis-v0", vectorization_mode=mode, **kwargs)
            for mode in ("async", "sync")}
    try:
        first = {mode: env.reset(seed=3)[0] for mode, env in envs.items()}
        np.testing.assert_array_equal(first["async"], first["sync"])
        steps = {mode: env.step(np.array([1, 0])) for mode, env in envs.items()}
        for x, y in zip(steps["async"][:4], steps["sync"][:4], strict=True):
            np.testing.assert_array_equal(x, y)
    finally:
        for env in envs.values():
            env.close()


def test_native_vector_env_equals_sync_vector_env():
    kwargs = dict(num_envs=3, sampler=FAST, observation="swvd")
    native = gym.make_vec("gear_env:GearDiagnosis-v0", vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec("gear_env:GearDiagnosis-v0", vectorization_mode="sync", **kwargs)
    assert type(native.unwrapped).__name__ == "GearDiagnosisVectorEnv"
    assert native.single_observation_space == sync.single_observation_space
    a, _ = native.reset(seed=5)
    b, _ = sync.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    for step in range(4):  # terminate, autoreset (reward 0), terminate, autoreset
        actions = np.array([step % 2, 1, 0])
        ra, rb = native.step(actions), sync.step(actions)
        np.testing.assert_array_equal(ra[0], rb[0])
        for x, y in zip(ra[1:4], rb[1:4], strict=True):
            np.testing.assert_array_equal(x, y)
        if step % 2:
            assert not ra[2].any() and np.all(ra[1] == 0)  # NEXT_STEP: the reset step
        else:
            assert ra[2].all()
        np.testing.assert_array_equal(ra[4]["true_class"], rb[4]["true_class"])


def test_plain_resets_simulate_ahead_and_give_the_episodes_of_one_draw_per_reset(monkeypatch):
    """A reset without seed or options simulates LOOKAHEAD episodes in one batch; the episodes are those of
    one at a time, also when something draws from ``np_random`` between resets, a reset takes options, or a
    seed restarts the generator (the look-ahead is dropped each time), on an MT19937 generator as on PCG64."""
    from gear_env.envs import diagnosis

    batches = []
    inner = diagnosis.simulate_batch
    monkeypatch.setattr(diagnosis, "simulate_batch", lambda s: batches.append(len(s)) or inner(s))

    def trace(lookahead):
        monkeypatch.setattr(diagnosis, "LOOKAHEAD", lookahead)
        batches.clear()
        env = make("GearDiagnosis-v0", observation="spectrum")
        out = [env.reset(seed=3)]
        for k in range(9):
            env.step(0)
            if k == 0:  # a generator whose state holds an array (PCG64's is ints)
                env.unwrapped.np_random = np.random.Generator(np.random.MT19937(7))
            if k == 5:
                env.unwrapped.np_random.random()  # a draw the episodes ahead did not expect
            out.append(env.reset(options={"sampler": {"fault_probability": 1.0}}) if k == 2 else
                       env.reset(seed=4) if k == 7 else env.reset())
        return out, list(batches)

    assert diagnosis.LOOKAHEAD == 4
    ahead, ahead_batches = trace(4)
    alone, alone_batches = trace(1)
    assert alone_batches == [1] * 10
    # the seed; 4 at once (the next reset takes the second); options; 4 at once (the next takes the second); the
    # draw in between drops the rest: 4 at once (the next takes the second); the seed; 4 at once
    assert ahead_batches == [1, 4, 1, 4, 4, 1, 4]
    for (obs_a, info_a), (obs_b, info_b) in zip(ahead, alone, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert info_a == info_b


@pytest.fixture(scope="module")
def quick_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("envdata") / "quick"
    build_dataset(QUICK, out, workers=1)
    return out


def test_replay_mode_serves_stored_episodes_and_passes_the_checkers(quick_dataset):
    env = gym.make("gear_env:GearDiagnosis-v0", observation="stft", dataset=str(quick_dataset), split="train")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env)
        sb3_check_env(env, warn=True)
    obs, info = env.reset(seed=3)
    # The episode is the stored sample the seed's first draw picks, and nothing else draws from it.
    from gymnasium.utils import seeding

    from gear_env.data import open_split

    split = open_split(quick_dataset, "train")
    pick = int(seeding.np_random(3)[0].integers(len(split)))
    assert info["scenario_json"] == split.scenario(pick).to_json(indent=None)
    # The replayed observation equals the one computed from the stored scenario re-simulated.
    live = gym.make("gear_env:GearDiagnosis-v0", observation="stft", sampler=FAST)
    live_obs, _ = live.reset(seed=0, options={"scenario": Scenario.from_json(info["scenario_json"])})
    np.testing.assert_array_equal(obs, live_obs)


def test_memory_stays_flat_over_10000_episodes(quick_dataset):
    env = gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(quick_dataset))
    env.reset(seed=0)
    for _ in range(200):
        env.reset()
        env.step(0)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(10_000):
        env.reset()
        env.step(1)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    assert growth < 1_000_000, f"memory grew by {growth} bytes over 10,000 episodes"


def test_sb3_agents_train_on_both_envs(quick_dataset):
    from stable_baselines3 import PPO

    env = gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(quick_dataset))
    PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0).learn(1024)
    active = gym.make("gear_env:GearActiveDiagnosis-v0", observation="spectrum",
                      sampler={"duration_s": 0.1, "channels": ["y1", "y2"]}, max_windows=3)
    PPO("MultiInputPolicy", active, n_steps=64, batch_size=32, n_epochs=1, seed=0).learn(128)


def test_active_env_budget_truncation_and_channels():
    env = make("GearActiveDiagnosis-v0", observation="spectrum", max_windows=2, window_cost=0.1)
    obs, info = env.reset(seed=1)
    assert obs["budget"][0] == 0.5 and info["windows_used"] == 1
    k = 2  # binary classes; action k asks for the next window on channel 0
    obs, reward, terminated, truncated, info = env.step(k)
    assert reward == pytest.approx(-0.1) and not terminated and not truncated and obs["budget"][0] == 1.0
    obs, reward, terminated, truncated, info = env.step(k)  # the budget is spent: undecided, the worst cost
    assert terminated and not truncated and info["undecided"] and reward == pytest.approx(-0.1 - 5.0)
    env.reset(seed=1)
    _, reward, terminated, _, info = env.step(info["true_class"])
    assert terminated and reward == 0.0 and info["correct"]


@pytest.mark.parametrize("env_id", IDS)
def test_a_step_after_the_end_or_before_reset_is_refused(env_id):
    env = make(env_id, observation="spectrum")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(0)
    env.reset(seed=0)
    _, _, terminated, truncated, _ = env.step(0)  # a decision
    assert terminated and not truncated
    with pytest.raises(RuntimeError, match=r"the episode has ended .*: call reset\(\) before step\(\)"):
        env.step(0)
    env.reset(seed=0)
    env.step(0)  # a new episode accepts a step again


def test_the_active_env_enforces_its_own_budget():
    """max_windows = 8 gives 8 windows, whatever the registration; the step after the budget ends the episode
    undecided."""
    env = gym.make("gear_env:GearActiveDiagnosis-v0", observation="spectrum", max_windows=8,
                   sampler={"duration_s": 0.05})
    assert env.spec.max_episode_steps == 8 and env.spec.reward_threshold == REWARD_THRESHOLD
    assert gym.make("gear_env:GearDiagnosis-v0", sampler=FAST).spec.max_episode_steps == 1
    env.reset(seed=0)
    look = 2  # binary classes: action 2 asks for the next window on channel 0
    for windows in range(2, 9):
        _, _, terminated, truncated, info = env.step(look)
        assert not (terminated or truncated) and info["windows_used"] == windows
    _, _, terminated, truncated, info = env.step(look)
    assert terminated and not truncated and info["undecided"] and "declared" not in info
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(0)


def test_human_rendering_is_refused_without_a_display():
    """Headless, the envs offer rgb_array only and refuse 'human' when made, through ``gym.make`` too (which
    would otherwise hand the mode to Gymnasium's HumanRendering wrapper, failing at reset for want of pygame)."""
    import gymnasium as gym

    from gear_env.envs import GearActiveDiagnosisEnv, GearDiagnosisEnv
    from gear_env.envs.common import RENDER_MODES

    if "human" in RENDER_MODES:
        pytest.skip("this machine has a display")
    refused = r"render_mode = 'human' must be None or one of \['rgb_array'\] \('human' needs a display"
    for cls, env_id in ((GearDiagnosisEnv, "GearDiagnosis-v0"), (GearActiveDiagnosisEnv, "GearActiveDiagnosis-v0")):
        assert cls.metadata["render_modes"] == ["rgb_array"]
        with pytest.raises(ValueError, match=refused):
            cls(render_mode="human", sampler=FAST)
        with pytest.raises(ValueError, match=refused):
            gym.make(env_id, render_mode="human", sampler=FAST)


def test_render_rgb_array():
    env = make("GearDiagnosis-v0", observation="spectrum", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3 and image.std() > 0


@pytest.mark.filterwarnings("ignore:.*render_mode='ascii' that is not in the possible render_modes")
@pytest.mark.parametrize("kwargs,match", [
    (dict(observation="wavelet"), r"observation = 'wavelet' must be one of"),
    (dict(observation=[]), r"observation = \[\] must be a kind or a non-empty list"),
    (dict(classes="none"), r"classes = 'none' must be one of"),
    (dict(costs=[[0, -1], [5, 0]]), r"costs must be a 2 x 2 matrix of finite, non-negative numbers"),
    (dict(costs=[[0, 1, 2]]), r"costs must be a 2 x 2 matrix"),
    (dict(sampler={"duration_s": -1.0}), r"ScenarioSampler.duration_s = -1.0 is outside"),
    (dict(render_mode="ascii"), r"render_mode = 'ascii' must be None or one of"),
])
def test_bad_configuration_raises_naming_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("gear_env:GearDiagnosis-v0", **kwargs)


def test_bad_active_configuration():
    with pytest.raises(ValueError, match=r"max_windows = 0 must be an integer from 1 to 64"):
        gym.make("gear_env:GearActiveDiagnosis-v0", max_windows=0)
    with pytest.raises(ValueError, match=r"window_cost = -0.5 must be a finite number >= 0"):
        gym.make("gear_env:GearActiveDiagnosis-v0", window_cost=-0.5)
    with pytest.raises(ValueError, match=r"num_envs = 0 must be an integer >= 1"):
        gym.make_vec("gear_env:GearDiagnosis-v0", num_envs=0, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("options,match", [
    ({"sampler": {"channels": ("y1", "y2")}}, r"channels = \('y1', 'y2'\) would change the observation space"),
    ({"sampler": {"sample_rate_Hz": 25000.0}}, r"sample_rate_Hz = 25000.0 differs from the env's 20000.0 Hz"),
    ({"sampler": {"channel": "y2"}}, r"unknown ScenarioSampler fields \['channel'\]"),
    ({"sampler": "y2"}, r"reset options\['sampler'\] = 'y2' must be a dict"),
    ({"scenario": "s"}, r"reset options\['scenario'\] = 's' must be a Scenario"),
    ({"window": 2}, r"reset options: unknown key 'window'; allowed: 'sampler'"),
    ([("sampler", {})], r"reset options = .* must be a dict"),
])
def test_reset_options_that_would_leave_the_observation_space_are_refused(env_id, options, match):
    """Both envs take the same reset options and refuse what would put observations outside the space
    (another channel count, another rate) or is malformed; a four-channel scenario is refused, and an
    option that keeps the space is served."""
    from gear_env import Scenario, Sensor

    env = make(env_id, observation="spectrum")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)
    with pytest.raises(ValueError, match=r"channels = \('x1', 'y1', 'x2', 'y2'\) would change the observation"):
        env.reset(seed=0, options={"scenario": Scenario(sensor=Sensor(channels=("x1", "y1", "x2", "y2")),
                                                        duration_s=1.0)})
    obs, _ = env.reset(seed=0, options={"sampler": {"fault_probability": 1.0}})
    assert env.observation_space.contains(obs)


def test_replay_mode_takes_only_the_episode_option(quick_dataset):
    env = gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(quick_dataset))
    with pytest.raises(ValueError, match=r"replay mode serves the dataset's stored episodes and takes no options "
                                         r"but 'episode'"):
        env.reset(seed=0, options={"sampler": {"fault_probability": 1.0}})
    env.reset(seed=0)
    stored = DatasetSplit(str(quick_dataset), "train")
    n = len(stored)
    for i in (0, n - 1):  # the option serves stored sample i, whatever the seed
        obs, info = env.reset(seed=i + 7, options={"episode": i})
        assert info["scenario_json"] == stored.scenario(i).to_json(indent=None)
        again, _ = env.reset(options={"episode": i})
        np.testing.assert_array_equal(obs, again)
    for bad in (n, -1, 1.0, True):
        with pytest.raises(ValueError, match=rf"reset options\['episode'\] = {bad!r} must be an int from 0 to {n - 1}"):
            env.reset(options={"episode": bad})
    simulated = gym.make("gear_env:GearDiagnosis-v0", observation="spectrum")
    with pytest.raises(ValueError, match=r"reset options\['episode'\] picks a stored episode: it applies to replay "
                                         r"mode only"):
        simulated.reset(options={"episode": 0})
