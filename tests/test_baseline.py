"""Machines with a history: the recipe and store notion, the baseline reference and novelty score, the torch
dataset, the env with ``baseline=k`` (through ``gym.make``, both checkers) and ``diagnose --baseline``."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from sklearn.covariance import LedoitWolf
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env  # noqa: F401 - registers the envs
from gear_env import Scenario
from gear_env.data import GearDataset, build_dataset, open_split
from gear_env.data.build import compute_chunk
from gear_env.data.read import machine_windows
from gear_env.data.recipe import RecipeError, parse_recipe
from gear_env.learn.baseline import (
    MIN_BASELINE,
    Reference,
    alarm_threshold,
    leave_one_out_scores,
    novelty_scores,
    relative_features,
)
from gear_env.sampler import ScenarioSampler

MACHINES = """name = "machines"
seed = 3
store_signals = true

[machines]
baseline_windows = 5
windows = 3
baseline_sampler = { mean_torque_Nm = [0.5, 0.6], load_families = ["constant"] }

[sampler]
duration_s = 0.15
fault_wheels = ["pinion"]
fault_probability = 1.0
fault_kinds = ["breakage", "wear"]
[sampler.solver]
method = "exact"
warmup_s = 0.05

[splits.train]
machines = 2

[splits.test]
machines = 1

[features.spectrum]
kind = "spectrum"
segment_length = 256
band_Hz = [0.0, 8000.0]
"""


def _built(tmp_path_factory, name: str, recipe: str):
    """The dataset of ``recipe``, built in a folder of its own."""
    base = tmp_path_factory.mktemp(name)
    (base / f"{name}.toml").write_text(recipe)
    build_dataset(base / f"{name}.toml", base / "data", workers=1)
    return base / "data"


@pytest.fixture(scope="module")
def machines(tmp_path_factory):
    return _built(tmp_path_factory, "machines", MACHINES)


def test_the_novelty_score_is_ledoit_wolf_mahalanobis_over_the_leave_one_out_scale():
    """Against scikit-learn's LedoitWolf (an independent route: it inverts the d x d covariance, ours uses the
    Woodbury identity on the k baseline rows): equal to 1e-9 relative, for d > k and d < k."""
    rng = np.random.default_rng(0)
    for k, d in ((8, 300), (12, 5)):
        base = rng.standard_normal((k, d)) * rng.uniform(0.5, 2.0, d)
        x = rng.standard_normal((6, d))
        ref = Reference.fit(base)
        loo = [LedoitWolf().fit(np.delete(base, i, 0)).mahalanobis(base[i:i + 1])[0] for i in range(k)]
        np.testing.assert_allclose(ref.scale, np.median(loo), rtol=1e-9)
        np.testing.assert_allclose(ref.novelty(x), LedoitWolf().fit(base).mahalanobis(x) / np.median(loo), rtol=1e-9)
        assert leave_one_out_scores(base).shape == (k,) and np.all(np.isfinite(leave_one_out_scores(base)))
        # A window far from the baseline scores far above the alarm threshold; one drawn like it does not.
        assert ref.novelty(base.mean(0) + 10 * base.std(0))[0] > 10 * alarm_threshold(base)
        np.testing.assert_allclose(ref.log_ratio(base).mean(0), 0, atol=1e-12)
        assert np.all(np.abs(ref.zscore(base)) < k)


def test_a_reference_refuses_too_few_windows_nan_and_another_feature():
    rng = np.random.default_rng(1)
    with pytest.raises(ValueError, match=f"at least {MIN_BASELINE} healthy windows"):
        Reference.fit(rng.standard_normal((MIN_BASELINE - 1, 4)))
    with pytest.raises(ValueError, match="NaN or inf"):
        Reference.fit(np.full((6, 4), np.nan))
    with pytest.raises(ValueError, match="all identical"):
        Reference.fit(np.ones((6, 4)))
    with pytest.raises(ValueError, match=r"shape \(5,\); the baseline's have \(4,\)"):
        Reference.fit(rng.standard_normal((6, 4))).novelty(np.zeros((1, 5)))
    with pytest.raises(ValueError, match=f"at least {MIN_BASELINE + 1} healthy windows"):
        alarm_threshold(rng.standard_normal((MIN_BASELINE, 4)))


def test_a_machine_recipe_is_validated_with_named_keys():
    for change, message in (
        (("[machines]", "chunk_size = 8\n[machines]"), "chunk_size is set by"),
        (("machines = 2", "size = 2"), "counts its splits in machines"),
        (("baseline_windows = 5", "baseline_windows = 1"), r"machines.baseline_windows = 1 must be 0 \(no history\) "
                                                           r"or >= 2"),
        (("windows = 3\n", "windows = 3\nshared_fault = 1\n"), "machines.shared_fault = 1 must be of type bool"),
        (('load_families = ["constant"] }', 'fault_kinds = ["crack"] }'),
         "machines.baseline_sampler.fault_kinds cannot differ"),
        (("windows = 3\n", "windows = 3\nhistory = 2\n"), "unknown key 'machines.history'"),
    ):
        with pytest.raises(RecipeError, match=message):
            parse_recipe(MACHINES.replace(*change), "m.toml")
    recipe = parse_recipe(MACHINES)
    assert recipe.chunk_size == 8 and recipe.splits["train"].size == 16 and recipe.splits["train"].machines == 2
    assert recipe.splits["train"].baseline_sampler.fault_probability == 0.0
    plain = MACHINES.replace(MACHINES[MACHINES.index("[machines]"):MACHINES.index("[sampler]")], "")
    with pytest.raises(RecipeError, match="counts its splits in size"):
        parse_recipe(plain, "m.toml")


def test_a_machine_is_one_chunk_its_history_healthy_and_its_windows_share_the_machine(machines):
    split = open_split(machines, "train")
    labels = split.labels()
    np.testing.assert_array_equal(labels["machine"], np.repeat([0, 1], 8))
    np.testing.assert_array_equal(labels["baseline"], np.tile([True] * 5 + [False] * 3, 2))
    assert not (labels["faulty"] | labels["worn"])[labels["baseline"]].any()
    assert (labels["faulty"] | labels["worn"])[~labels["baseline"]].all()  # fault_probability = 1
    fractions = labels["load_fraction"][labels["baseline"]]
    assert fractions.min() >= 0.5 - 1e-9 and fractions.max() <= 0.6 + 1e-9  # the history's own loads
    scenarios = [split.scenario(i) for i in range(len(split))]
    for m in (0, 1):
        own = [s for s, lab in zip(scenarios, labels["machine"], strict=True) if lab == m]
        assert all(s.transmission == own[0].transmission and s.errors == own[0].errors
                   and s.sensor.path == own[0].sensor.path for s in own)
        assert len({s.seed for s in own}) == 8  # each window its own load path and noise
    assert scenarios[0].transmission != scenarios[8].transmission  # two machines, two gear stages
    assert split.store.manifest["machines"] == {"baseline_windows": 5, "windows": 3, "shared_fault": False}
    again = compute_chunk(MACHINES, "train", 1)  # a chunk recomputed alone gives the stored arrays
    np.testing.assert_array_equal(again["features/spectrum"], split.feature("spectrum")[8:16])


def test_a_sampler_draws_the_same_way_on_a_given_machine():
    sampler = ScenarioSampler(duration_s=0.15)
    own = sampler.sample(np.random.default_rng(4))
    machine = sampler.machine(own.seed)
    again = sampler.sample(np.random.default_rng(4), machine)
    assert again == own
    other = sampler.sample(np.random.default_rng(5), machine)
    assert other.transmission == own.transmission and other.load != own.load
    with pytest.raises(ValueError, match="machine = 3 must be a Machine"):
        sampler.sample(np.random.default_rng(4), 3)
    with pytest.raises(ValueError, match=r"seed = -1 must be an integer in \[0, 2\*\*63\)"):
        sampler.machine(-1)


def test_features_against_the_baseline_and_the_refusals(machines):
    split = open_split(machines, "train")
    labels = split.labels()
    x = split.feature("spectrum")[:].reshape(len(split), -1).astype(np.float64) / 10  # dB -> log10
    rows, rel = relative_features(x, labels)
    np.testing.assert_array_equal(rows, np.flatnonzero(~labels["baseline"]))
    d = x.shape[1]
    np.testing.assert_allclose(rel[:, d:2 * d], x[rows] - x[:5].mean(0)[None] * (labels["machine"][rows] == 0)[:, None]
                               - x[8:13].mean(0)[None] * (labels["machine"][rows] == 1)[:, None], atol=1e-9)
    idx, scores = novelty_scores(x, labels)
    assert idx.tolist() == rows.tolist() and np.all(np.isfinite(scores))
    idx, loo = novelty_scores(x, labels, leave_one_out=True)
    assert idx.tolist() == np.flatnonzero(labels["baseline"]).tolist()
    bad = dict(labels, faulty=labels["faulty"] | labels["baseline"])
    with pytest.raises(ValueError, match="machine 0's baseline holds 5 faulty or worn windows"):
        machine_windows(bad)
    with pytest.raises(ValueError, match="no machines"):
        machine_windows(dict(labels, machine=np.full(16, -1)))


def test_the_torch_dataset_serves_each_later_window_with_its_machines_baseline(machines, tmp_path):
    data = GearDataset(machines, "train", "spectrum", baseline=4)
    assert len(data) == 6
    (x, b), y = data[3]  # machine 1's first later window
    stored = open_split(machines, "train").feature("spectrum")
    np.testing.assert_array_equal(x.numpy(), stored[13])
    np.testing.assert_array_equal(b.numpy(), stored[8:12])
    assert int(y) == int(open_split(machines, "train").labels()["faulty"][13])
    with pytest.raises(ValueError, match="at least that many baseline windows per machine; .* has 5 per machine"):
        GearDataset(machines, "train", "spectrum", baseline=6)


def test_the_env_with_a_baseline_passes_both_checkers_through_gym_make(machines):
    kwargs = {"observation": "spectrum", "baseline": 2, "sampler": {"duration_s": 0.15},
              "baseline_sampler": {"mean_torque_Nm": [0.5, 0.6]}}
    env = gym.make("GearDiagnosis-v0", render_mode="rgb_array", **kwargs)
    assert env.observation_space["baseline"].shape == (2 * 128,)
    obs, info = env.reset(seed=7)
    again, _ = env.reset(seed=7)
    assert all(np.array_equal(obs[k], again[k]) for k in obs)
    assert not np.array_equal(obs["baseline"][:128], obs["baseline"][128:])  # two windows, not one twice
    check_env(env, skip_render_check=False)
    sb3_check_env(env)
    replay = gym.make("GearDiagnosis-v0", render_mode="rgb_array", observation="spectrum", baseline=3,
                      dataset=str(machines), split="train")
    assert len(replay.unwrapped.diagnosis.replay) == 6  # the later windows
    obs, info = replay.reset(options={"episode": 0})
    scenario = Scenario.from_json(info["scenario_json"])
    assert scenario == open_split(machines, "train").scenario(5)
    check_env(replay, skip_render_check=False)
    sb3_check_env(replay)
    for bad, message in (({"observation": ["spectrum", "order"]}, "needs one observation kind"),
                         ({"baseline_sampler": {"fault_kinds": ["crack"]}}, r"\['fault_kinds'\] cannot differ"),
                         ({"baseline": -1}, "baseline = -1 must be an integer >= 0"),
                         ({"dataset": str(machines), "baseline": 6, "sampler": None, "baseline_sampler": None},
                          "5 per machine")):
        with pytest.raises(ValueError, match=message):
            gym.make("GearDiagnosis-v0", **(kwargs | bad))


def test_diagnose_against_a_baseline_scores_the_record_and_refuses_a_foreign_baseline(machines, tmp_path, capsys):
    from gear_env.cli import main
    from gear_env.learn import save_model, train_classifier

    model, record = train_classifier(machines, "spectrum", epochs=1)
    save_model(model, tmp_path / "model", record)
    split = open_split(machines, "train")
    signals, fs = split.signals[:], 20000.0
    for i in range(16):
        np.savez(tmp_path / f"w{i}.npz", acceleration=signals[i, 0], sample_rate_Hz=fs)
    healthy = tmp_path / "healthy"
    healthy.mkdir()
    for i in range(5):  # machine 0's history
        (tmp_path / f"w{i}.npz").rename(healthy / f"w{i}.npz")
    capsys.readouterr()
    assert main(["diagnose", str(tmp_path / "w5.npz"), "--model", str(tmp_path / "model"), "--teeth", "20,40",
                 "--baseline", str(healthy), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    b = result["baseline"]
    assert b["records"] == 5 and b["windows"] == 5 and set(b["channels"]) == {"acceleration"}
    assert b["diagnosis"] in ("novel", "like its baseline") and len(b["channels"]["acceleration"]["windows"]) == 1
    np.savez(tmp_path / "loud.npz", acceleration=10 * signals[5, 0], sample_rate_Hz=fs)  # every bin +20 dB
    assert main(["diagnose", str(tmp_path / "loud.npz"), "--model", str(tmp_path / "model"), "--teeth", "20,40",
                 "--baseline", str(healthy)]) == 0
    assert "against its baseline: novel" in capsys.readouterr().out
    np.savez(tmp_path / "fast.npz", acceleration=signals[0, 0], sample_rate_Hz=2 * fs)
    for extra, message in (([str(tmp_path / "fast.npz")], "sampled at 40000 Hz, the record at 20000 Hz"),
                           ([str(healthy / "w0.npz")], "hold 1 window(s) of the model's feature; a baseline "
                            f"needs at least {MIN_BASELINE + 1}"),
                           ([str(tmp_path / "empty")], "holds no file")):
        (tmp_path / "empty").mkdir(exist_ok=True)
        assert main(["diagnose", str(tmp_path / "w5.npz"), "--model", str(tmp_path / "model"), "--teeth", "20,40",
                     "--baseline", *extra]) == 2
        assert message in capsys.readouterr().err


def test_the_active_env_looks_again_at_other_load_levels_of_the_same_machine():
    """``loads = 3``: the action picks the level and the channel; the levels share the machine and the fault,
    differ in load; ``loads = 1`` draws what it always did; both checkers pass through ``gym.make``."""
    kwargs = {"observation": "spectrum", "sampler": {"duration_s": 0.05, "channels": ["y1", "y2"]},
              "max_windows": 4}
    env = gym.make("GearActiveDiagnosis-v0", loads=3, render_mode="rgb_array", **kwargs)
    assert env.action_space.n == 2 + 3 * 2 and set(env.observation_space) == {"latest", "mean", "budget", "level"}
    obs, info = env.reset(seed=3)
    plain = gym.make("GearActiveDiagnosis-v0", **kwargs)
    plain_obs, plain_info = plain.reset(seed=3)
    assert info["scenario_json"] == plain_info["scenario_json"]  # the first level is the episode's scenario
    np.testing.assert_array_equal(obs["latest"], plain_obs["latest"])
    levels = env.unwrapped._levels(Scenario.from_json(info["scenario_json"]))
    first = Scenario.from_json(info["scenario_json"])
    assert all(s.transmission == first.transmission and s.fault == first.fault and s.load != first.load
               for s in levels)
    obs, reward, terminated, _, step_info = env.step(2 + 2 * 2 + 1)  # level 2, channel y2
    assert obs["level"][0] == 1.0 and step_info["load_level"] == 2 and not terminated
    looks = env.unwrapped.episode_looks
    assert len(looks) == 3 and looks[0].shape[:2] == (4, 2)
    assert not np.array_equal(obs["latest"], looks[0][0, 1])  # another load, another window
    np.testing.assert_array_equal(obs["latest"], looks[2][0, 1])
    assert env.render().ndim == 3
    for _ in range(2):
        env.step(2)
    _, _, terminated, _, step_info = env.step(2)  # four windows over the levels: the budget is spent
    assert terminated and step_info["undecided"]
    check_env(env, skip_render_check=False)
    sb3_check_env(env)
    with pytest.raises(ValueError, match="loads = 9 must be an integer from 1 to 8"):
        gym.make("GearActiveDiagnosis-v0", loads=9, **kwargs)


LEVELS = MACHINES.replace("baseline_windows = 5", "baseline_windows = 0\nshared_fault = true").replace(
    "fault_probability = 1.0", "fault_probability = 0.5").replace("duration_s = 0.15", "duration_s = 0.2").replace(
    "machines = 2", "machines = 4")


@pytest.fixture(scope="module")
def levels(tmp_path_factory):
    """Machines at three load levels each, one condition per machine, no history."""
    return _built(tmp_path_factory, "levels", LEVELS)


def test_a_machine_with_a_shared_fault_is_one_condition_at_several_loads(levels):
    split = open_split(levels, "train")
    labels = split.labels()
    np.testing.assert_array_equal(labels["machine"], np.repeat([0, 1, 2, 3], 3))
    assert not labels["baseline"].any() and split.store.manifest["machines"]["shared_fault"]
    scenarios = [split.scenario(i) for i in range(len(split))]
    for m in range(4):
        own = scenarios[3 * m: 3 * m + 3]
        assert all(s.fault == own[0].fault and s.transmission == own[0].transmission for s in own)
        assert len({s.load for s in own}) == 3
    assert {s.fault is None for s in scenarios[::3]} == {True, False}  # each machine its own condition
    # The rng is drawn as without sharing: the first later window and every load are those of a plain recipe.
    plain = compute_chunk(LEVELS.replace("shared_fault = true", "shared_fault = false"), "train", 2)
    alike = [Scenario.from_json(j) for j in plain["scenario"]]
    assert alike[0] == scenarios[6] and [s.load for s in alike] == [s.load for s in scenarios[6:9]]


def test_the_active_env_replays_a_machines_load_levels_through_gym_make(levels):
    kwargs = {"observation": "spectrum", "dataset": str(levels), "split": "train", "max_windows": 2, "loads": 3}
    env = gym.make("GearActiveDiagnosis-v0", render_mode="rgb_array", **kwargs)
    replay = env.unwrapped.replay
    assert len(replay) == 4 and replay.looks[0].shape[:3] == (3, 2, 1)
    obs, info = env.reset(options={"episode": 2})
    split = open_split(levels, "train")
    assert info["scenario_json"] == split.scenario(6).to_json(indent=None)
    looks = env.unwrapped.looks(np.asarray(split.signals[8], dtype=np.float64), split.tacho(8))
    obs, _, terminated, _, step_info = env.step(2 + 2)  # level 2, the only channel
    assert step_info["load_level"] == 2 and obs["level"][0] == 1.0 and not terminated
    np.testing.assert_array_equal(obs["latest"], looks[0, 0])  # the machine's third record, first window
    assert env.render().ndim == 3
    check_env(env, skip_render_check=False)
    sb3_check_env(env)
    with pytest.raises(ValueError, match=r"loads = 4 in replay mode needs .* at least 4 per machine"):
        gym.make("GearActiveDiagnosis-v0", **(kwargs | {"loads": 4}))


def test_replayed_load_levels_need_a_shared_fault(machines):
    with pytest.raises(ValueError, match="machines of 3 later windows, shared_fault = false"):
        gym.make("GearActiveDiagnosis-v0", observation="spectrum", dataset=str(machines), max_windows=1, loads=2)
