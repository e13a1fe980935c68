"""Agent scripts end to end, the learnability check and its label-shuffled control."""

import json
import runpy
from pathlib import Path

import pytest
from easy_task import EASY_SAMPLER, ORDER_FEATURE, SPECTRUM_FEATURE

from gear_env.data import build_dataset

ROOT = Path(__file__).resolve().parents[1]

EASY = """name = "easy"
seed = 5
chunk_size = 16
""" + EASY_SAMPLER + """[splits.train]
size = 96
[splits.test]
size = 48
""" + SPECTRUM_FEATURE + """[features.stft]
kind = "stft"
window_length = 256
hop = 64
band_Hz = [0.0, 8000.0]
""" + ORDER_FEATURE


@pytest.fixture(scope="module")
def easy(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("easy")
    recipe = base / "easy.toml"
    recipe.write_text(EASY)
    build_dataset(recipe, base / "data", workers=1)
    return base / "data"


def run_script(name: str, args: list[str]):
    module = runpy.run_path(str(ROOT / "agents" / f"{name}.py"), run_name="agents")
    return module["main"](args)


def test_classifier_learns_an_easy_split_and_the_shuffled_control_does_not(easy, tmp_path):
    record = run_script("train_classifier", ["--dataset", str(easy), "--feature", "spectrum", "--out",
                                             str(tmp_path / "m"), "--epochs", "20", "--eval-splits", "test"])
    assert record["metrics"]["test"]["accuracy"] > 0.95
    control = run_script("train_classifier", ["--dataset", str(easy), "--feature", "spectrum", "--out",
                                              str(tmp_path / "c"), "--epochs", "20", "--eval-splits", "test",
                                              "--shuffle-labels"])
    assert control["metrics"]["test"]["balanced_accuracy"] < 0.75  # chance is 0.5; 48 test samples


def test_scripts_write_outputs_and_evaluation_reproduces_training_metrics(easy, tmp_path, capsys):
    out = tmp_path / "cnn"
    record = run_script("train_classifier", ["--dataset", str(easy), "--feature", "stft", "--out", str(out),
                                             "--epochs", "2", "--eval-splits", "test", "--target", "fault_type"])
    for name in ("weights.npz", "config.json"):
        assert (out / name).is_file()
    assert any((out / "tensorboard").iterdir())
    capsys.readouterr()
    metrics = run_script("evaluate", ["--model", str(out), "--dataset", str(easy), "--split", "test"])
    # The saved model runs in numpy, training's evaluation in torch: the same counts, floats to 1e-6.
    trained = record["metrics"]["test"]
    assert metrics.keys() == trained.keys()
    for key, value in trained.items():
        assert metrics[key] == (pytest.approx(value, abs=1e-6) if isinstance(value, float) else value), key
    printed = json.loads(capsys.readouterr().out)
    assert printed["balanced_accuracy"] == metrics["balanced_accuracy"] and printed["classes"][0] == "healthy"
    saved = json.loads((out / "config.json").read_text())
    assert saved["metrics"]["test"] == trained


def test_the_default_out_follows_the_feature_and_each_epoch_is_printed(easy, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    run_script("train_classifier", ["--dataset", str(easy), "--feature", "spectrum", "--epochs", "2",
                                    "--eval-splits", "test"])
    assert (tmp_path / "results" / "models" / "spectrum" / "weights.npz").is_file()
    err = capsys.readouterr().err
    assert "epoch 1/2: training loss " in err and "epoch 2/2: training loss " in err


def test_bad_training_arguments_are_clear(easy, tmp_path):
    from gear_env.learn import train_classifier

    with pytest.raises(ValueError, match=r"epochs = 0 must be an integer >= 1"):
        train_classifier(easy, "spectrum", epochs=0)
    with pytest.raises(ValueError, match=r"target = 'size' must be one of"):
        train_classifier(easy, "spectrum", target="size")
    with pytest.raises(ValueError, match=r"feature = 'swvd' is not stored"):
        train_classifier(easy, "swvd")
    with pytest.raises(ValueError, match=r"holds no saved model"):
        from gear_env.learn import load_model

        load_model(tmp_path)


def test_benchmark_runs_end_to_end_on_a_tiny_recipe(tmp_path, capsys):
    import json

    from gear_env.benchmark import TEST_SETS, run_benchmark
    from gear_env.learn import load_model

    text = (ROOT / "datasets" / "ood-quick.toml").read_text()
    for big, small in (("size = 512", "size = 48"), ("size = 128", "size = 24"), ("size = 64", "size = 12")):
        text = text.replace(big, small)
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(text)
    small = {"seeds": (0, 1), "epochs": 2, "agent_seeds": (0,), "agent_steps": 256}
    lines = []
    out = tmp_path / "bench"
    features = {"spectrum", "swvd", "indicators"}
    result = run_benchmark(out, "quick", recipe=recipe, workers=1, settings=small, features=sorted(features),
                           log=lines.append)
    stages = [line for line in lines if line.startswith("[")]
    assert [line[:4] for line in stages] == ["[1/3", "[2/3", "[3/3"], stages  # a line per stage, in order
    assert lines[0].startswith("estimate: dataset about ") and "classifiers and agents about" in lines[0]
    assert "classifiers and agents about" in stages[1] and "min more" in stages[1]  # again after the dataset
    err = capsys.readouterr().err
    assert "tiny" in err and "classifiers" in err  # the dataset's and the classifiers' progress bars
    assert result["agents_s"] > 0.0 and len(result["agents"]) == 1
    (agent,) = result["agents"].values()
    assert agent["episodes"] == {"validation": 24, "test": 24}  # every stored episode, as the classifiers see them
    assert set(result["features"]) == features  # only those asked for, though the dataset stores them all
    assert list(result["test_sets"]) == list(TEST_SETS)  # every held-out set of the issue is scored
    for row in result["features"].values():
        for name, scores in row["test_sets"].items():
            for metric in ("balanced_accuracy", "auc", "false_alarm_rate", "detection_rate"):
                m = scores[metric]
                assert len(m["per_seed"]) == 2 and 0.0 <= m["mean"] <= 1.0, (name, metric, m)
                assert m["ci95"][0] <= m["mean"] <= m["ci95"][1]
    saved = json.loads((out / "results.json").read_text())  # strict JSON: no NaN
    assert saved["features"]["spectrum"]["test_sets"]["confound"]["samples"] == 24
    assert saved["detection_by_severity"]["features"]["swvd"]["count"]
    # Every model is saved where agents/evaluate.py and gear-env diagnose read it.
    for feature in features:
        for seed in (0, 1):
            model, record = load_model(out / "models" / feature / f"seed{seed}")
            assert record["config"]["feature"] == feature and record["config"]["seed"] == seed
    for name in ("results.json", "results.md", "accuracy.png", "severity.png", "confound.png", "hardest.png"):
        assert (out / name).stat().st_size > 100
    md = (out / "results.md").read_text()
    assert "| indicators |" in md and "unseen gearboxes" in md and "AUC" in md and "| order_swvd |" not in md
    assert "Trivial baselines: a constant answer" in md and "| always 'faulty' (trivial) | 0.500 | 0.500 |" in md
    with pytest.raises(ValueError, match=r"settings: unknown keys \['speed'\]"):
        run_benchmark(tmp_path / "x", "quick", settings={"speed": 1})


def test_sb3_agents_train_evaluate_and_save(easy_signals, tmp_path):
    result = run_script("train_sb3", ["--dataset", str(easy_signals), "--eval-split", "test", "--timesteps", "512",
                                      "--eval-episodes", "50", "--out", str(tmp_path / "ppo")])
    ev = result["evaluation"]
    assert ev["episodes"] == 50 and 0.0 <= ev["accuracy"] <= 1.0 and ev["mean_windows"] == 1.0
    assert (tmp_path / "ppo" / "model.zip").is_file() and (tmp_path / "ppo" / "result.json").is_file()
    active = run_script("train_sb3", ["--env", "GearActiveDiagnosis-v0", "--algo", "dqn", "--window-s", "0.1",
                                      "--max-windows", "2", "--timesteps", "300", "--eval-episodes", "10",
                                      "--out", str(tmp_path / "dqn")])
    assert 1.0 <= active["evaluation"]["mean_windows"] <= 2.0
    with pytest.raises(ValueError, match=r"split = 'tset' is not in the dataset"):
        run_script("train_sb3", ["--dataset", str(easy_signals), "--eval-split", "tset",
                                 "--out", str(tmp_path / "bad")])
    assert not (tmp_path / "bad" / "tensorboard").exists()  # refused before any training


@pytest.fixture(scope="module")
def easy_signals(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("easy_signals")
    recipe = base / "easy.toml"
    recipe.write_text(EASY.replace('chunk_size = 16', 'chunk_size = 16\nstore_signals = true'))
    build_dataset(recipe, base / "data", workers=1)
    return base / "data"


@pytest.mark.parametrize("name", ["train_classifier", "train_sb3", "evaluate"])
def test_agents_help_shows_each_flag_with_its_docstring_and_default(name, capsys):
    import dataclasses

    module = runpy.run_path(str(ROOT / "agents" / f"{name}.py"), run_name="agents")
    with pytest.raises(SystemExit) as stop:
        module["main"](["--help"])
    assert stop.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    assert "python agents/" in text  # the script's examples
    for field in dataclasses.fields(module["Args"]):
        assert f"--{field.name.replace('_', '-')}" in text
        if field.type != "bool":
            assert f"(default: {field.default!r})" in text or f"(default: {field.default})" in text, field.name
