"""GearActiveDiagnosis-v0 with the posterior of a fixed classifier, replayed episodes, the recurrent agent, and
the active benchmark (fixed-k classifiers against the agent)."""

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from easy_task import EASY_SAMPLER
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env  # noqa: F401 - registers the envs
from gear_env.active_benchmark import (
    decide_k,
    evidence_spread,
    fixed_k,
    run_active_benchmark,
    sequential_test,
    tune_threshold,
)
from gear_env.data import build_dataset
from gear_env.data.recipe import parse_recipe
from gear_env.diagnose import diagnose
from gear_env.envs.posterior import LOG_ODDS_CLIP
from gear_env.learn import save_model, train_classifier
from gear_env.learn.rl import evaluate_agent, make_agent
from gear_env.sampler import ScenarioSampler
from gear_env.serialize import to_dict

ID = "gear_env:GearActiveDiagnosis-v0"
WINDOWS = """name = "tiny-windows"
seed = 3
chunk_size = 16
""" + EASY_SAMPLER + """[splits.train]
size = 32
[features.indicators]
kind = "indicators"
samples_per_rev = 128
mesh_order = 20
revolutions = 2
"""
EPISODES = WINDOWS.replace('name = "tiny-windows"', 'name = "tiny-episodes"\nstore_signals = true').replace(
    "duration_s = 0.15", "duration_s = 0.6").replace("[splits.train]\nsize = 32", """[splits.train]
size = 16
[splits.validation]
size = 8
[splits.test]
size = 8""")
FOUR = {"max_windows": 4}  # 4 windows of 0.15 s: the episodes' 0.6 s


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A per-window indicators classifier (32 windows of 0.15 s, 20 epochs) and 0.6 s episodes (4 windows)."""
    base = tmp_path_factory.mktemp("active")
    (base / "windows.toml").write_text(WINDOWS)
    (base / "episodes.toml").write_text(EPISODES)
    build_dataset(base / "windows.toml", base / "windows", workers=1)
    build_dataset(base / "episodes.toml", base / "episodes", workers=1)
    model, record = train_classifier(base / "windows", "indicators", epochs=20)
    save_model(model, base / "classifier", record)
    return base


def _posterior(tiny, **kwargs):
    """The posterior env; simulated, on the classifier's easy task (a window it can read at every speed)."""
    easy = {} if "dataset" in kwargs else {"sampler": to_dict(parse_recipe(WINDOWS).splits["train"].sampler)}
    return gym.make(ID, **({"observation": "posterior", "classifier": str(tiny / "classifier")} | FOUR | easy
                           | kwargs))


@pytest.mark.parametrize("mode", ["simulated", "replay"])
def test_the_posterior_env_passes_both_checkers_as_made(tiny, mode):
    extra = {"dataset": str(tiny / "episodes"), "split": "validation"} if mode == "replay" else {}
    env = _posterior(tiny, render_mode="rgb_array", **extra)
    assert env.spec.max_episode_steps == 4
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env)  # the render check included: render_mode is set
        sb3_check_env(_posterior(tiny, **extra), warn=True)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"latest", "mean", "budget"} and obs["latest"].shape == (1,)
    assert abs(obs["latest"][0]) <= LOG_ODDS_CLIP and obs["mean"][0] == obs["latest"][0]


def test_replayed_evidence_is_what_diagnose_gives_each_window(tiny):
    """The env's log-odds of each window of a stored episode equal ``diagnose``'s per-window probabilities
    of that record (float32 observations: to 1e-4)."""
    from gear_env.data.read import DatasetSplit

    env = _posterior(tiny, dataset=str(tiny / "episodes"), split="test")
    data = DatasetSplit(tiny / "episodes", "test")
    for i in (0, 5):
        result = diagnose(np.asarray(data.signals[i], dtype=np.float64).T, fs_Hz=20000.0, teeth=(20, 40),
                          model_dir=tiny / "classifier", shaft_speed=data.tacho(i))
        windows = next(iter(result["channels"].values()))["windows"]
        expected = [np.log(w["probabilities"]["faulty"]) - np.log(w["probabilities"]["healthy"]) for w in windows]
        np.testing.assert_allclose(env.replay.looks[i][0, :, 0, 0], np.clip(expected, -10, 10), atol=1e-4)


def test_the_running_mean_is_the_evidence_so_far_and_the_budget_is_the_envs(tiny):
    env = _posterior(tiny, dataset=str(tiny / "episodes"), window_cost=0.1, costs=[[0, 1], [1, 0]])
    obs, info = env.reset(seed=2)
    looks = env.replay.looks[env._index][0, :, 0, 0]
    seen = [obs["latest"][0]]
    for used in (2, 3, 4):
        obs, reward, terminated, truncated, info = env.step(2)  # the next window, channel 0
        seen.append(obs["latest"][0])
        assert reward == pytest.approx(-0.1) and not (terminated or truncated) and info["windows_used"] == used
        assert obs["mean"][0] == pytest.approx(np.mean(seen), abs=1e-6)
        assert obs["budget"][0] == pytest.approx(used / 4)
    np.testing.assert_array_equal(seen, looks)
    _, reward, terminated, truncated, _ = env.step(2)  # the budget is spent: undecided, the worst cost
    assert terminated and not truncated and reward == pytest.approx(-1.1)


def test_replay_takes_the_datasets_own_sampler_and_splits_its_episodes(tiny):
    """Without sampler= or a classifier, a replayed episode of 0.6 s is 4 windows of 0.15 s of the dataset's
    own rig and solver (the easy task's Newmark, not the default exact solver)."""
    env = gym.make(ID, observation="spectrum", dataset=str(tiny / "episodes"), max_windows=4)
    sampler = env.diagnosis.sampler
    assert env.diagnosis.window_s == pytest.approx(0.15) and sampler.solver.method == "newmark"
    assert env.observation_space.contains(env.reset(seed=0)[0])
    assert gym.make(ID, observation="spectrum", dataset=str(tiny / "episodes"), max_windows=2).diagnosis.window_s == 0.3


def test_same_seed_same_episodes_in_replay(tiny):
    a, b = (_posterior(tiny, dataset=str(tiny / "episodes")) for _ in range(2))
    for seed in (0, 1, 7):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert ia["scenario_json"] == ib["scenario_json"] and oa["latest"] == ob["latest"]


@pytest.mark.parametrize("kwargs,match", [
    (dict(observation="posterior"), r"classifier = None: observation 'posterior' needs a classifier folder"),
    (dict(observation="spectrum", classifier="x"), r"classifier = 'x': observation 'posterior' needs .* only it"),
    (dict(observation="wavelet"), r"observation = 'wavelet' must be one kind of"),
    (dict(max_windows=65), r"max_windows = 65 must be an integer from 1 to 64"),
    (dict(window_cost=float("nan")), r"window_cost = nan must be a finite number >= 0"),
    (dict(split="test"), r"split = 'test' applies to replay mode only"),
])
def test_bad_active_arguments_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ID, **kwargs)


def test_a_classifier_or_dataset_that_does_not_fit_is_refused(tiny):
    with pytest.raises(ValueError, match=r"trained on windows of 3000 samples at 20000.0 Hz; the env records 5000 "
                                         r"at 20000.0 Hz: give the sampler duration_s = 0.15"):
        _posterior(tiny, sampler={"duration_s": 0.25})
    # The paper task's heaviest load slows the pinion to 1167 rpm; 3 pulses in 0.15 s need 1201 rpm.
    with pytest.raises(ValueError, match=r"'indicators' feature reads 2 revolutions, which a window of 0.15 s "
                                         r"starting anywhere holds only above 1201 rpm; the sampler's gearbox slows "
                                         r"to 1167 rpm"):
        _posterior(tiny, sampler=to_dict(ScenarioSampler.paper(duration_s=0.15)))
    with pytest.raises(ValueError, match=r"classes = 'fault_type': the posterior observation is a healthy/faulty"):
        _posterior(tiny, classes="fault_type")
    with pytest.raises(ValueError, match=r"stores 0.6 s at 20000.0 Hz on channels \['y1'\]; the env needs 5 windows "
                                         r"of 0.15 s \(0.75 s\)"):
        _posterior(tiny, dataset=str(tiny / "episodes"), max_windows=5)
    with pytest.raises(ValueError, match=r"holds no saved model"):
        _posterior(tiny, classifier=str(tiny / "episodes"))
    env = _posterior(tiny)
    with pytest.raises(ValueError, match=r"window_cost = -1 must be a finite number >= 0"):
        env.window_cost = -1


def test_reset_options_are_those_of_the_one_shot_env(tiny):
    env = _posterior(tiny)
    obs, info = env.reset(seed=0, options={"sampler": {"fault_probability": 1.0}})
    assert info["faulty"] and env.observation_space.contains(obs)
    with pytest.raises(ValueError, match=r"reset options: unknown key 'window'; allowed: 'sampler'"):
        env.reset(options={"window": 1})
    replay = _posterior(tiny, dataset=str(tiny / "episodes"))
    with pytest.raises(ValueError, match=r"replay mode serves the dataset's stored episodes and takes no options"):
        replay.reset(options={"sampler": {"fault_probability": 1.0}})


def test_a_recurrent_agent_trains_and_is_evaluated_with_its_state(tiny):
    env = _posterior(tiny, dataset=str(tiny / "episodes"), window_cost=0.01, costs=[[0, 1], [1, 0]])
    agent = make_agent(env, "recurrent_ppo", seed=0, n_steps=64, batch_size=32)
    agent.learn(128)
    scores = evaluate_agent(agent, _posterior(tiny, dataset=str(tiny / "episodes"), split="test"), 16, 1)
    assert 1.0 <= scores["mean_windows"] <= 4.0 and 0.0 <= scores["balanced_accuracy"] <= 1.0
    assert scores == evaluate_agent(agent, _posterior(tiny, dataset=str(tiny / "episodes"), split="test"), 16, 1)
    # "all": every stored episode once, in order, as the fixed rules see them; the seed then changes nothing
    test = _posterior(tiny, dataset=str(tiny / "episodes"), split="test")
    every = evaluate_agent(agent, test, "all", 1)
    assert every["episodes"] == len(test.unwrapped.replay) == 8 and every == evaluate_agent(agent, test, "all", 5)
    with pytest.raises(ValueError, match=r"episodes = 'all' scores every stored episode: the env must replay"):
        evaluate_agent(agent, _posterior(tiny), "all", 1)
    with pytest.raises(ValueError, match=r"episodes = 0 must be an int >= 1 or 'all'"):
        evaluate_agent(agent, test, 0, 1)


def test_the_episode_option_replays_a_stored_episode(tiny):
    env = _posterior(tiny, dataset=str(tiny / "episodes"), split="test")
    for i in range(len(env.unwrapped.replay)):
        obs, info = env.reset(seed=100 + i, options={"episode": i})
        looks, stored = env.unwrapped.replay.episode(i)
        assert info["scenario_json"] == stored["scenario_json"]
        np.testing.assert_array_equal(obs["latest"], looks[0, 0, 0])
    with pytest.raises(ValueError, match=r"reset options\['episode'\] = 8 must be an int from 0 to 7"):
        env.reset(options={"episode": 8})


def test_fixed_k_and_its_threshold():
    """Two windows: the first says nothing, the second tells the truth; the threshold is tuned to the best
    balanced accuracy, the nearest to 0 of equal ones."""
    truth = np.array([0, 0, 1, 1])
    log_odds = np.array([[1.0, -2.0], [-1.0, -3.0], [1.0, 2.0], [-1.0, 3.0]])
    assert fixed_k(log_odds, truth, 1, 0.0)["balanced_accuracy"] == 0.5
    t = tune_threshold(log_odds[:, :2].mean(axis=1), truth)
    assert t == 0.0  # means -0.5, -2, 1.5, 1: every t in [-0.5, 1) separates them; 0 is the nearest to 0
    assert fixed_k(log_odds, truth, 2, t) == {"k": 2, "threshold": 0.0, "balanced_accuracy": 1.0,
                                              "ci95": [1.0, 1.0], "false_alarm_rate": 0.0}
    gain = fixed_k(log_odds, truth, 2, t, k1=decide_k(log_odds, 1, 0.0))["minus_k1"]  # the second window's worth
    assert gain["mean"] == 0.5 and 0.0 <= gain["ci95"][0] <= gain["ci95"][1] <= 1.0
    inverted = np.array([3.0, 4.0, 1.0, 2.0])  # faulty ranked below healthy: no threshold beats chance
    assert tune_threshold(inverted, truth) == 0.0
    assert fixed_k(inverted[:, None], truth, 1, 0.0)["balanced_accuracy"] == 0.5


def test_the_active_benchmark_runs_end_to_end_on_tiny_recipes(tiny, tmp_path):
    result = run_active_benchmark(
        tmp_path, recipes={"windows": tiny / "windows.toml", "episodes": tiny / "episodes.toml"}, workers=1,
        settings={"max_windows": 4, "window_costs": (0.01,), "seeds": (0,), "timesteps": 128,
                  "classifier_epochs": 2}, log=lambda _: None)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["summary"] == json.loads(json.dumps(result["summary"]))
    assert [r["k"] for r in saved["fixed_k"]["test"]] == [1, 2, 3, 4]
    assert saved["episodes"] == {"train": 16, "validation": 8, "test": 8}
    assert all(v >= 0.0 for v in saved["evidence_spread"]["test"].values())
    agent = saved["agents"][0]
    assert agent["learning_curve"] and 1.0 <= agent["test"]["mean_windows"] <= 4.0
    for split in ("validation", "test"):  # paired differences: the same episodes' decisions
        fixed = saved["fixed_k"][split]
        assert fixed[0]["minus_k1"] == {"mean": 0.0, "ci95": [0.0, 0.0]}
        for row in fixed[1:] + saved["sequential_test"][split]:
            assert row["minus_k1"]["mean"] == pytest.approx(row["balanced_accuracy"] - fixed[0]["balanced_accuracy"])
        best = max(fixed, key=lambda r: r["balanced_accuracy"])["k"]
        paired = saved["summary"]["agents"]["0.01"][split]
        for name, k in (("minus_k1", 1), ("minus_best_fixed_k", best)):
            assert paired[name]["k"] == k and paired[name]["mean"] == pytest.approx(
                agent[split]["balanced_accuracy"] - fixed[k - 1]["balanced_accuracy"])
            assert -1.0 <= paired[name]["ci95"][0] <= paired[name]["ci95"][1] <= 1.0
    md = (tmp_path / "results.md").read_text()
    assert "| fixed k = 4" in md and "paired" in md
    for figure in ("accuracy_vs_windows.png", "learning_curves.png"):
        assert (tmp_path / figure).stat().st_size > 1000
    with pytest.raises(ValueError, match=r"settings: unknown keys \['seed'\]"):
        run_active_benchmark(tmp_path, settings={"seed": 1})


def test_the_levels_preset_scores_rules_spread_over_load_levels_and_an_agent_that_picks_them(tiny, tmp_path,
                                                                                             capsys):
    """Episodes of machines at two load levels: the rules read the first level or alternate; the agent's env has
    one action per level; the spread rule's k = 2 reads the first window of each level."""
    from gear_env.active_benchmark import PRESETS, SPREAD, window_orders
    from gear_env.cli import main

    levels = EPISODES.replace("[sampler]", "[machines]\nbaseline_windows = 0\nwindows = 2\nshared_fault = true\n"
                              "[sampler]", 1).replace("chunk_size = 16\n", "")
    for split, n in (("train", 16), ("validation", 8), ("test", 8)):
        levels = levels.replace(f"[splits.{split}]\nsize = {n}", f"[splits.{split}]\nmachines = {n // 2}")
    (tmp_path / "levels.toml").write_text(levels)
    result = run_active_benchmark(
        tmp_path, "levels", recipes={"windows": tiny / "windows.toml", "episodes": tmp_path / "levels.toml"},
        workers=1, settings={"max_windows": 4, "loads": 2, "window_costs": (0.01,), "seeds": (0,), "timesteps": 128,
                             "classifier_epochs": 2}, log=lambda _: None)
    assert result["loads"] == 2 and result["episodes"] == {"train": 8, "validation": 4, "test": 4}
    assert [r["k"] for r in result["fixed_k_spread"]["test"]] == [1, 2, 3, 4]
    k1, spread1 = result["fixed_k"]["test"][0], result["fixed_k_spread"]["test"][0]
    assert k1["balanced_accuracy"] == spread1["balanced_accuracy"]  # both read the first level's first window
    best = result["summary"]["best_fixed_k_test"]
    rows = result["fixed_k"]["test"] + result["fixed_k_spread"]["test"]
    assert best["balanced_accuracy"] == max(r["balanced_accuracy"] for r in rows)
    assert result["agents"][0]["test"]["mean_windows"] <= 4.0
    md = (tmp_path / "results.md").read_text()
    assert "| fixed k = 3 spread over 2 loads" in md and "2 load levels" in md
    odds = np.arange(12.0).reshape(1, 2, 6)  # level 0: 0..5, level 1: 6..11
    np.testing.assert_array_equal(window_orders(odds)[SPREAD], [[0, 6, 1, 7, 2, 8]])
    assert set(window_orders(odds[:, :1])) == {"same load"}
    with pytest.raises(SystemExit):  # the CLI offers the presets there are
        main(["benchmark-active", "--preset", "none"])
    assert f"choose from {', '.join(map(repr, PRESETS))}" in capsys.readouterr().err


def test_the_agent_script_trains_a_recurrent_agent_on_the_posterior(tiny, tmp_path):
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "agents" / "train_sb3.py"
    main = runpy.run_path(str(script), run_name="agents")["main"]
    result = main(["--env", "GearActiveDiagnosis-v0", "--algo", "recurrent_ppo", "--observation", "posterior",
                   "--classifier", str(tiny / "classifier"), "--dataset", str(tiny / "episodes"), "--max-windows", "4",
                   "--timesteps", "128", "--eval-episodes", "all", "--out", str(tmp_path / "rppo")])
    # every stored episode of the test split once (it holds 8)
    assert result["evaluation"]["episodes"] == 8 and 1.0 <= result["evaluation"]["mean_windows"] <= 4.0
    assert (tmp_path / "rppo" / "model.zip").is_file()
    for bad, message in ((["--eval-episodes", "many"], r"--eval-episodes = 'many' must be an int >= 1 or 'all'"),
                         (["--eval-episodes", "0"], r"--eval-episodes = '0' must be"),
                         (["--eval-episodes", "all"], r"--eval-episodes all .* give --dataset too")):
        with pytest.raises(ValueError, match=message):  # refused before any training
            main(bad + ["--out", str(tmp_path / "x")])
    with pytest.raises(ValueError, match=r"--classifier applies to GearActiveDiagnosis-v0"):
        main(["--classifier", str(tiny / "classifier"), "--out", str(tmp_path / "x")])
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(script), "--classifier", str(tiny / "classifier"), "--out",
                           str(tmp_path / "x")], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "train_sb3.py: error: --classifier applies to GearActiveDiagnosis-v0 (observation posterior), not "
        "GearDiagnosis-v0"]  # one line, no traceback


def test_the_evidence_spread_splits_within_from_between_episodes():
    spread = evidence_spread(np.array([[1.0, 3.0], [-1.0, -3.0]]))  # episode means +-2, each +-1 around it
    assert spread == {"within_episode_variance": 1.0, "between_episode_variance": 4.0, "mean_absolute_log_odds": 2.0}


def test_the_sequential_test_stops_once_the_evidence_leaves_its_bounds():
    truth = np.array([0, 1, 1])
    log_odds = np.array([[-3.0, 0.0, 0.0], [0.5, 0.5, 0.5], [0.2, -0.1, 2.0]])
    r = sequential_test(log_odds, truth, threshold=0.0, bound=1.0)
    # episode 0 stops at once (-3), episode 1 after 3 windows (sum 1.5 > 1), episode 2 at the last (sum 2.1)
    assert r["mean_windows"] == pytest.approx((1 + 3 + 3) / 3) and r["balanced_accuracy"] == 1.0
    assert sequential_test(log_odds, truth, threshold=0.0, bound=100.0)["mean_windows"] == 3.0
