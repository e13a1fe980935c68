"""Bad input gets one clear ValueError naming the parameter, the value and what is allowed (table-driven)."""

import importlib
import json

import gymnasium as gym
import numpy as np
import pytest

from gear_env import (
    Gearbox,
    RandomLoad,
    SawtoothLoad,
    Scenario,
    Sensor,
    SolverSettings,
    Transmission,
    Wear,
    simulate_batch,
)
from gear_env.cli import main

CASES = [
    # (what, call, message pattern)
    ("Newmark asked for an absurd accuracy", lambda: Scenario(solver=SolverSettings(method="newmark",
                                                                                   max_frequency_error=1e-300)),
     r"Newmark would take \d+ steps per output sample .* max_frequency_error = 1e-300 .* at most 4096"),
    ("a massless bearing block, Newmark", lambda: Scenario(
        transmission=Transmission(gearbox=Gearbox(block1_mass_kg=1e-30)), solver=SolverSettings(method="newmark")),
     r"Newmark would take \d+ steps per output sample"),
    ("a massless bearing block, exact", lambda: Scenario(transmission=Transmission(gearbox=Gearbox(
        block1_mass_kg=1e-30))), r"highest eigenfrequency at \d+ Hz .* above SolverSettings.max_mode_Hz"),
    ("wear that leaves no mesh", lambda: Wear(severity=1.0),
     r"Wear.severity = 1.0 is outside the allowed range \[0, 1\)"),
    ("no scenarios at all", lambda: simulate_batch(None), r"scenarios = None must be a sequence of Scenario"),
    ("one scenario, not a sequence", lambda: simulate_batch(Scenario(duration_s=0.01)),
     r"must be a sequence of Scenario \(simulate\(\) takes one\)"),
    ("a negative block size", lambda: simulate_batch([Scenario(duration_s=0.01)], block_steps=-5),
     r"block_steps = -5 must be None or an integer >= 1"),
    ("scenario JSON that is not text", lambda: Scenario.from_json(None),
     r"scenario JSON = None must be a str"),
    ("a load faster than the samples", lambda: Scenario(load=SawtoothLoad(frequency_Hz=1e7)),
     r"Scenario.load = SawtoothLoad\(.*\) varies at 1e\+07 Hz, above half the sample rate \(10000 Hz\)"),
    ("a random load wider than the samples", lambda: Scenario(load=RandomLoad(bandwidth_Hz=1e12)),
     r"varies at 1e\+12 Hz, above half the sample rate"),
    ("a billion seconds", lambda: Scenario(duration_s=1e9),
     r"Scenario.duration_s = 1000000000.0 at sensor.sample_rate_Hz = 20000.0 gives 20000000000000 samples; at most "
     r"134217728"),
    ("a terahertz sensor", lambda: Scenario(sensor=Sensor(sample_rate_Hz=1e12)),
     r"gives 1000000000000 samples; at most 134217728"),
    ("costs that are not numbers", lambda: gym.make("gear_env:GearDiagnosis-v0", costs="abc"),
     r"costs must be a 2 x 2 matrix of finite, non-negative numbers; got 'abc'"),
]


@pytest.mark.parametrize("what,call,match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(what, call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_version_is_printed(capsys):
    from gear_env import __version__

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"gear-env {__version__}"


def _cli_error(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("gear-env: error: ") and "Traceback" not in err
    return err


def test_a_damaged_manifest_is_named(tmp_path, capsys):
    import zarr

    root = zarr.open_group(str(tmp_path / "ds"), mode="w")
    root.attrs["manifest"] = {"package": "gear-env", "splits": {"train": 4}}
    err = _cli_error(["dataset", "info", str(tmp_path / "ds")], capsys)
    assert "the dataset's manifest lacks package_version, recipe_name" in err


@pytest.fixture
def record(tmp_path):
    path = tmp_path / "record.csv"
    np.savetxt(path, np.random.default_rng(0).standard_normal(20000), delimiter=",")
    return path


def _diagnose(record, model, *extra):
    return ["diagnose", str(record), "--fs", "20000", "--teeth", "20,40", "--shaft-speed", "1300", "--model",
            str(model), *extra]


def test_a_model_record_missing_keys_is_named(tmp_path, record, capsys):
    model = tmp_path / "model"
    model.mkdir()
    (model / "model.pt").write_bytes(b"x")
    (model / "config.json").write_text(json.dumps({"config": {"classes": ["healthy", "faulty"]}}))
    assert "config.json lacks config.input_shape: not a record save_model wrote" in _cli_error(
        _diagnose(record, model), capsys)
    (model / "config.json").write_text("{not json")
    assert "config.json is not the JSON save_model writes" in _cli_error(_diagnose(record, model), capsys)


def test_truncated_weights_are_named(tmp_path, record, capsys):
    model = tmp_path / "model"
    model.mkdir()
    (model / "config.json").write_text(json.dumps({
        "config": {"input_shape": [1, 257], "classes": ["healthy", "faulty"]},
        "signal": {"feature_params": {"kind": "spectrum"}, "sample_rate_Hz": 20000.0, "teeth": [20, 40],
                   "window_samples": 5000}}))
    (model / "model.pt").write_bytes(b"PK\x03\x04 truncated")
    assert "model.pt cannot be read as this model's weights" in _cli_error(_diagnose(record, model), capsys)


def test_a_missing_tachometer_file_is_named(tmp_path, record, capsys):
    argv = _diagnose(record, tmp_path)
    argv[argv.index("1300")] = str(tmp_path / "tacho.csv")
    assert f"--shaft-speed = {tmp_path / 'tacho.csv'} does not exist" in _cli_error(argv, capsys)


def test_simulate_refuses_a_folder_and_a_path_under_a_file_before_simulating(tmp_path, capsys, monkeypatch):
    simulate_module = importlib.import_module("gear_env.simulate")  # gear_env.simulate is the function
    scenario = tmp_path / "s.json"
    scenario.write_text(Scenario(duration_s=0.01, solver=SolverSettings(warmup_s=0.005)).to_json())

    def never(*args, **kwargs):
        raise AssertionError("simulated although the output cannot be written")

    monkeypatch.setattr(simulate_module, "simulate", never)
    folder = tmp_path / "out"
    folder.mkdir()
    assert f"--out = {folder} is a folder" in _cli_error(["simulate", str(scenario), "--out", str(folder)], capsys)
    assert list(folder.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.json"]
    (tmp_path / "a_file").write_text("x")
    _cli_error(["simulate", str(scenario), "--out", str(tmp_path / "a_file" / "run.npz")], capsys)


def test_running_out_of_memory_is_one_line(tmp_path, capsys, monkeypatch):
    simulate_module = importlib.import_module("gear_env.simulate")  # gear_env.simulate is the function
    scenario = tmp_path / "s.json"
    scenario.write_text(Scenario(duration_s=0.01, solver=SolverSettings(warmup_s=0.005)).to_json())

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(simulate_module, "simulate", exhausted)
    assert "out of memory" in _cli_error(["simulate", str(scenario), "--out", str(tmp_path / "r.npz")], capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]  # no temporary file left


@pytest.mark.parametrize("content", [b"\x00\x01binary", b"\xff\xfe\xfa", b'{"load": '], ids=["binary", "not utf-8",
                                                                                              "truncated JSON"])
def test_garbage_scenario_and_sampler_files_are_named(content, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_bytes(content)
    assert f"{bad}: " in _cli_error(["simulate", str(bad), "--out", str(tmp_path / "r.npz")], capsys)
    assert f"--sampler {bad}: " in _cli_error(["sample", "--n", "1", "--seed", "0", "--sampler", str(bad), "--out",
                                               str(tmp_path / "s")], capsys)


def test_vector_env_actions_of_the_wrong_shape_are_refused():
    envs = gym.make_vec("gear_env:GearDiagnosis-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        sampler={"duration_s": 0.05, "solver": {"warmup_s": 0.05}}, observation="spectrum")
    envs.reset(seed=0)
    for actions in (np.array([1, 0, 1]), np.array([[1], [0]]), np.int64(1)):
        with pytest.raises(ValueError, match=r"actions has shape .*; this vector env takes one action per "
                                             r"sub-environment, shape \(2,\)"):
            envs.step(actions)
