"""Agent scripts end to end, the learnability check and its label-shuffled control."""

import json
import runpy
from pathlib import Path

import pytest

from gear_env.data import build_dataset

ROOT = Path(__file__).resolve().parents[1]

EASY = """name = "easy"
seed = 5
chunk_size = 16
[sampler]
duration_s = 0.15
fault_probability = 0.5
fault_kinds = ["breakage"]
fault_wheels = ["pinion"]
severity_range = [0.9, 1.0]
fixed_loads = [{ kind = "constant", torque_Nm = 20.5 }]
snr_dB_range = [30.0, 40.0]
[sampler.solver]
method = "newmark"
max_frequency_error = 3e-4
warmup_s = 0.05
[sampler.realism]
nuisances = []  # the clean task: an easy split, one gear stage (Newmark's step then fits the whole batch)
[splits.train]
size = 96
[splits.test]
size = 48
[features.spectrum]
kind = "spectrum"
segment_length = 1024
band_Hz = [0.0, 8000.0]
[features.stft]
kind = "stft"
window_length = 256
hop = 64
band_Hz = [0.0, 8000.0]
[features.order]
kind = "order"
samples_per_rev = 128
revolutions = 2
max_order = 60.0
"""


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
    for name in ("model.pt", "config.json"):
        assert (out / name).is_file()
    assert any((out / "tensorboard").iterdir())
    capsys.readouterr()
    metrics = run_script("evaluate", ["--model", str(out), "--dataset", str(easy), "--split", "test"])
    assert metrics == record["metrics"]["test"]
    printed = json.loads(capsys.readouterr().out)
    assert printed["balanced_accuracy"] == metrics["balanced_accuracy"] and printed["classes"][0] == "healthy"
    saved = json.loads((out / "config.json").read_text())
    assert saved["metrics"]["test"] == metrics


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
    from gear_env.benchmark import run_benchmark

    text = (ROOT / "datasets" / "ood-quick.toml").read_text()
    for big, small in (("size = 384", "size = 48"), ("size = 128", "size = 32"), ("size = 256", "size = 32")):
        text = text.replace(big, small)
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(text)
    small = {"seeds": (0, 1), "epochs": 3, "agent_steps": 256, "agent_episodes": 16, "active_steps": 64,
             "active_episodes": 4}
    lines = []
    result = run_benchmark(tmp_path / "bench", "quick", recipe=recipe, workers=1, settings=small, log=lines.append)
    stages = [line for line in lines if line.startswith("[")]
    assert [line[:4] for line in stages] == ["[1/3", "[2/3", "[3/3"], stages  # a line per stage, in order
    assert "tiny" in capsys.readouterr().err  # the dataset's progress bar
    assert result["agents_s"] > 0.0
    assert set(result["features"]) == {"spectrum", "envelope", "stft", "swvd", "order"}
    assert len(result["agents"]) == 2
    for row in result["agents"].values():
        assert 0.0 <= row["out_of_distribution"][0] <= 1.0 and 1.0 <= row["mean_windows"][0] <= 3.0
    for row in result["features"].values():
        for key in ("in_distribution", "out_of_distribution"):
            mean, half = row[key]
            assert 0.0 <= mean <= 1.0 and half >= 0.0
    for name in ("results.json", "results.md", "accuracy.png", "confusion.png", "hardest.png"):
        assert (tmp_path / "bench" / name).stat().st_size > 100
    assert "| swvd |" in (tmp_path / "bench" / "results.md").read_text()
    with pytest.raises(ValueError, match=r"settings: unknown keys \['speed'\]"):
        run_benchmark(tmp_path / "x", "quick", settings={"speed": 1})


def test_diagnose_cli_equals_the_in_memory_pipeline_and_rejects_bad_records(easy, tmp_path, capsys):
    import numpy as np

    from gear_env import ConstantLoad, Scenario, Sensor, ToothBreakage, simulate
    from gear_env.cli import main
    from gear_env.diagnose import diagnose

    for feature in ("spectrum", "order"):
        run_script("train_classifier", ["--dataset", str(easy), "--feature", feature, "--out",
                                        str(tmp_path / feature), "--epochs", "5", "--eval-splits", ""])
    r = simulate(Scenario(load=ConstantLoad(20.5), fault=ToothBreakage("pinion", 2, 1.0), duration_s=0.45,
                          sensor=Sensor(channels=("x1", "y1"), snr_dB=35.0), seed=4))
    csv = tmp_path / "record.csv"
    np.savetxt(csv, r.acceleration.T, delimiter=",", header="x1,y1", comments="")
    rpm = float(r.speed_rpm.mean())
    for feature in ("spectrum", "order"):
        expected = diagnose(r.channel("y1"), fs_Hz=20000.0, teeth=(20, 40), shaft_speed=rpm,
                            model_dir=tmp_path / feature)
        assert expected["windows"] == 3
        capsys.readouterr()
        assert main(["diagnose", str(csv), "--channel", "y1", "--fs", "20000", "--teeth", "20,40",
                     "--shaft-speed", str(rpm), "--model", str(tmp_path / feature), "--json"]) == 0
        assert json.loads(capsys.readouterr().out) == expected
    assert expected["diagnosis"] in ("healthy", "faulty") and 0.5 <= expected["probability"] <= 1.0
    short = tmp_path / "short.npy"
    np.save(short, r.channel("y1")[:1000])
    bad_nan = tmp_path / "nan.csv"
    bad_nan.write_text("y1\n1.0\nnan\n2.0\n")
    model = ["--model", str(tmp_path / "spectrum")]
    ok = ["--fs", "20000", "--teeth", "20,40", "--shaft-speed", "1300"]
    for argv, message in (
        ([str(csv), "--channel", "z9", *ok], "--channel = 'z9' is not a column"),
        ([str(bad_nan), *ok], "contains NaN or inf"),
        ([str(short), *ok], "one window needs 3000"),
        ([str(csv), "--fs", "25000", *ok[2:]], "does not match the model's sampling"),
        ([str(csv), *ok[:2], "--teeth", "21,40", *ok[4:]], "does not match the model's gearbox"),
        ([str(csv), *ok[:2], "--teeth", "20", *ok[4:]], "must be two positive integers"),
        ([str(tmp_path / "missing.csv"), *ok], "does not exist"),
    ):
        assert main(["diagnose", *argv, *model]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err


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
