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
max_frequency_error = 3e-4
warmup_s = 0.05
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
    result = run_benchmark(tmp_path / "bench", "quick", recipe=recipe, workers=1, log=lambda *_: None)
    assert set(result["features"]) == {"spectrum", "envelope", "stft", "swvd", "order"}
    for row in result["features"].values():
        for key in ("in_distribution", "out_of_distribution"):
            mean, half = row[key]
            assert 0.0 <= mean <= 1.0 and half >= 0.0
    for name in ("results.json", "results.md", "accuracy.png", "confusion.png", "hardest.png"):
        assert (tmp_path / "bench" / name).stat().st_size > 100
    assert "| swvd |" in (tmp_path / "bench" / "results.md").read_text()
