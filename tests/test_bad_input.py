"""Bad input gets one clear ValueError naming the parameter, the value and what is allowed (table-driven)."""

import dataclasses
import importlib
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env
import gear_env.features
from gear_env import (
    Gearbox,
    Motor,
    RandomLoad,
    SawtoothLoad,
    Scenario,
    Sensor,
    SolverSettings,
    ToothSpall,
    Transmission,
    Wear,
    simulate_batch,
)
from gear_env.cli import main
from gear_env.features import STFT, EnvelopeSpectrum, OrderSTFT, Spectrum, WignerVille
from gear_env.physics.errors import ManufacturingErrors
from gear_env.physics.rating import Rating
from gear_env.physics.tolerances import tolerances
from gear_env.realism import REALISTIC_TRANSMISSION, Realism
from gear_env.sampler import ScenarioSampler

CASES = [
    # (what, call, message pattern)
    ("Newmark asked for an absurd accuracy", lambda: Scenario(solver=SolverSettings(method="newmark",
                                                                                   max_frequency_error=1e-300)),
     r"Newmark would take \d+ steps per output sample .* max_frequency_error = 1e-300 .* at most 4096"),
    ("a massless bearing block, Newmark", lambda: Scenario(
        transmission=Transmission(gearbox=Gearbox(block1_mass_kg=1e-30)), solver=SolverSettings(method="newmark")),
     r"Newmark would take \d+ steps per output sample"),
    ("a massless bearing block, exact", lambda: Scenario(transmission=Transmission(gearbox=Gearbox(
        block1_mass_kg=1e-30))), r"highest eigenfrequency at [\d.e+]+ Hz .* above SolverSettings.max_mode_Hz"),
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
     r"Scenario.duration_s = 1000000000.0 at sensor.sample_rate_Hz = 20000.0 gives 2e\+13 samples; at most "
     r"134217728"),
    ("a terahertz sensor", lambda: Scenario(sensor=Sensor(sample_rate_Hz=1e12)),
     r"gives 1e\+12 samples; at most 134217728"),
    ("costs that are not numbers", lambda: gym.make("gear_env:GearDiagnosis-v0", costs="abc"),
     r"costs must be a 2 x 2 matrix of finite, non-negative numbers; got 'abc'"),
    ("a spall past the contact path", lambda: ToothSpall(position=0.9, width=0.5),
     r"ToothSpall\(position=0.9, width=0.5\) spans 0.65 .. 1.15 of the contact path, past its ends 0 .. 1"),
    ("mass damping that makes the matrices singular", lambda: Gearbox(mass_damping_per_s=1e300),
     r"Gearbox.mass_damping_per_s = 1e\+300 is outside the allowed range \[0, 10000\]"),
    ("mesh damping that gives NaN", lambda: Gearbox(mesh_damping_ratio=1e300),
     r"Gearbox.mesh_damping_ratio = 1e\+300 is outside the allowed range \[0, 10\]"),
    ("a motor at 1e300 rpm", lambda: Motor(synchronous_speed_rpm=1e300),
     r"Motor.synchronous_speed_rpm = 1e\+300 is outside the allowed range \(0, 100000\]"),
    ("a warm-up of 1e300 s", lambda: Scenario(solver=SolverSettings(warmup_s=1e300)),
     r"Scenario.solver.warmup_s = 1e\+300 at sensor.sample_rate_Hz = 20000.0 gives 2e\+304 warm-up samples; at most"),
    ("an accuracy grade range past the standard's", lambda: Realism(accuracy_grade=(4, 13)),
     r"Realism.accuracy_grade = \(4, 13\) must be a pair of ISO 1328 grades \(finest, coarsest\), integers with "
     r"0 <= finest <= coarsest <= 12"),
    ("an accuracy grade outside ISO 1328", lambda: ManufacturingErrors(accuracy_grade=13),
     r"ManufacturingErrors.accuracy_grade = 13 must be None or an ISO 1328 grade, an integer 0 .. 12"),
    ("a tolerance at grade 13", lambda: tolerances(0.003, 0.06, 13),
     r"accuracy grade = 13 is outside ISO 1328's grades 0 .. 12"),
    ("a material without data", lambda: Rating(material="bronze"),
     r"Rating.material = 'bronze' has no data; known materials: case-carburized, nitrided, through-hardened"),
    ("a load past the stage's overload limit",
     lambda: Scenario(transmission=REALISTIC_TRANSMISSION, load=gear_env.ConstantLoad(300.0)),
     r"Scenario.load peaks at 300 N m \(300 N m at the pinion\), 3.11 x the stage's rated torque 96.62 N m; its "
     r"overload limit \(static capacity, ISO 6336\) is 2.56 x"),
    ("sampled loads past the stage's overload limit", lambda: ScenarioSampler(max_peak_Nm=3.0),
     r"ScenarioSampler.max_peak_Nm = 3.0 is outside the allowed range \(0.3, 2.56\]: its top is the stage's "
     r"overload limit \(static capacity, ISO 6336\), in the units of torque_reference = 'stage'"),
    ("a sampler without a transmission", lambda: ScenarioSampler(transmission=None),
     r"ScenarioSampler.transmission = None must be a Transmission"),
    ("frequency ranges that are not a tuple", lambda: ScenarioSampler(frequency_ranges_Hz=None),
     r"ScenarioSampler.frequency_ranges_Hz = None must be a tuple of \(low, high\) pairs"),
    ("a window that is a number (scipy: a Kaiser beta)", lambda: WignerVille(fs_Hz=2e4, window=1e300),
     r"WignerVille.window = 1e\+300 must be a scipy.signal.get_window name"),
    ("a torch device that is not one", lambda: WignerVille(fs_Hz=2e4, backend="torch", device="abc"),
     r"WignerVille.device = 'abc' must be None or a torch device"),
    ("a device the numpy backend would ignore", lambda: WignerVille(fs_Hz=2e4, device="cuda"),
     r"WignerVille.device = 'cuda' needs backend = 'torch'"),
    ("an STFT backend that is not one", lambda: STFT(fs_Hz=2e4, backend="cupy"),
     r"STFT.backend = 'cupy' must be one of \('numpy', 'torch'\)"),
    ("an order map's device without torch", lambda: OrderSTFT(device="cuda:0"),
     r"OrderSTFT.device = 'cuda:0' needs backend = 'torch'"),
    ("an envelope without a band", lambda: EnvelopeSpectrum(fs_Hz=2e4, band_Hz=None),
     r"EnvelopeSpectrum.band_Hz = None: the envelope needs a \(low, high\) band"),
    ("a feature at 1e300 Hz", lambda: Spectrum(fs_Hz=1e300),
     r"Spectrum.fs_Hz = 1e\+300 is outside the allowed range \(0, 1e\+09\]"),
    ("a split without a dataset", lambda: gym.make("gear_env:GearDiagnosis-v0", split="test"),
     r"split = 'test' applies to replay mode only: give dataset= too"),
]


@pytest.mark.parametrize("what,call,match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(what, call, match):
    with pytest.raises(ValueError, match=match):
        call()


REQUIRED = {"Spectrum": {"fs_Hz": 2e4}, "STFT": {"fs_Hz": 2e4}, "WignerVille": {"fs_Hz": 2e4},
            "EnvelopeSpectrum": {"fs_Hz": 2e4, "band_Hz": (1e3, 2e3)}, "ConditionIndicators": {"mesh_order": 20}}
"""Arguments without a default, for the classes that have some."""
NOT_VALUES = [math.nan, math.inf, -math.inf, "abc", [1, 2], {"a": 1}]
"""Values no field of a public configuration takes."""


def _configurations():
    """Every public dataclass a user configures (not the results: Response, Feature)."""
    for module in (gear_env, gear_env.features):
        for name in module.__all__:
            cls = getattr(module, name)
            if dataclasses.is_dataclass(cls) and name not in ("Response", "Feature", "Kurtogram"):
                yield cls, REQUIRED.get(name, {})


def test_every_field_of_every_configuration_refuses_what_is_not_a_value():
    """NaN, infinities, text, lists and dicts in any field: a ValueError that names the class and the field
    (or, for a bound set by another field, that field), never another exception or silent acceptance."""
    problems, tried = [], 0
    for cls, required in _configurations():
        for field in dataclasses.fields(cls):
            for value in NOT_VALUES:
                if field.name == "window" and value == "abc" or field.name == "device" and value == "abc":
                    value = "no-such-name"
                tried += 1
                try:
                    cls(**(required | {field.name: value}))
                    problems.append(f"{cls.__name__}.{field.name} = {value!r} accepted")
                except ValueError as err:
                    if f"{cls.__name__}." not in str(err) and f"{cls.__name__}(" not in str(err):
                        problems.append(f"{cls.__name__}.{field.name} = {value!r}: {err}")
                except Exception as err:  # noqa: BLE001 - the point is to catch every other kind
                    problems.append(f"{cls.__name__}.{field.name} = {value!r}: {type(err).__name__}: {err}")
    assert tried > 1000
    assert not problems, "\n".join(problems)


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
    (model / "weights.npz").write_bytes(b"x")
    (model / "config.json").write_text(json.dumps({"config": {"classes": ["healthy", "faulty"]}}))
    assert "config.json lacks config.input_shape: not a record save_model wrote" in _cli_error(
        _diagnose(record, model), capsys)
    (model / "config.json").write_text("{not json")
    assert "config.json (the record save_model writes) is malformed JSON" in _cli_error(
        _diagnose(record, model), capsys)


@pytest.mark.parametrize(("section", "key", "value", "message"), [
    ("signal", "sample_rate_Hz", 0, "signal.sample_rate_Hz = 0 must be a number of Hz in (0, 1e7]"),
    ("signal", "sample_rate_Hz", "20000", "signal.sample_rate_Hz = '20000' must be a number of Hz"),
    ("signal", "window_samples", 0, "signal.window_samples = 0 must be an integer 16 .. 1e8"),
    ("signal", "teeth", [0, 40], "signal.teeth = [0, 40] must be two tooth counts"),
    ("config", "input_shape", [1, 0], "config.input_shape = [1, 0] must be 2 or 3 positive integers"),
    ("config", "classes", ["healthy"], "config.classes = ['healthy'] must be 2 or more distinct class names"),
    ("signal", "feature_params", {"kind": "spectrum", "fs_Hz": 20000.0, "band_Hz": [8000.0, 0.0]},
     "the model's feature_params do not build its 'spectrum' feature at its training rate 20000 Hz: "
     "Spectrum.band_Hz[1] = 0.0 is outside the allowed range (8000, 10000]"),
    ("signal", "feature_params", {"kind": "spectrum", "fs_Hz": 20000.0, "segment_length": 10**9},
     "the signal has 5000 samples, fewer than segment_length = 1000000000"),
    ("signal", "feature_params", {"kind": "spectrum"},
     "the model's feature_params.fs_Hz = None must equal its signal.sample_rate_Hz = 20000"),
])
def test_an_edited_model_record_value_is_named(tmp_path, record, capsys, section, key, value, message):
    """Every value a diagnosis reads from config.json is checked before it is used (no ZeroDivisionError)."""
    model = tmp_path / "model"
    model.mkdir()
    config = {"config": {"input_shape": [1, 257], "classes": ["healthy", "faulty"]},
              "signal": {"feature_params": {"kind": "spectrum", "fs_Hz": 20000.0}, "sample_rate_Hz": 20000.0,
                         "teeth": [20, 40], "window_samples": 5000}}
    config[section][key] = value
    (model / "config.json").write_text(json.dumps(config))
    from gear_env.learn.saved import weight_shapes

    np.savez(model / "weights.npz", **{k: np.zeros(s, np.float32) for k, s in weight_shapes((1, 257), 2).items()})
    assert message in _cli_error(_diagnose(record, model), capsys)


def test_truncated_weights_are_named(tmp_path, record, capsys):
    model = tmp_path / "model"
    model.mkdir()
    (model / "config.json").write_text(json.dumps({
        "config": {"input_shape": [1, 257], "classes": ["healthy", "faulty"]},
        "signal": {"feature_params": {"kind": "spectrum"}, "sample_rate_Hz": 20000.0, "teeth": [20, 40],
                   "window_samples": 5000}}))
    (model / "weights.npz").write_bytes(b"PK\x03\x04 truncated")
    assert "weights.npz cannot be read as this model's weights" in _cli_error(_diagnose(record, model), capsys)
    np.savez(model / "weights.npz", **{"head.2.bias": np.zeros(2, np.float32)})
    assert "weights.npz cannot be read as this model's weights: it holds {'head.2.bias': (2,)}" in _cli_error(
        _diagnose(record, model), capsys)
    (model / "weights.npz").unlink()
    (model / "model.pt").write_bytes(b"PK")
    assert "holds no saved model (weights.npz and config.json) (model.pt is the format before weights.npz: " \
        "retrain)" in _cli_error(_diagnose(record, model), capsys)


def test_a_missing_tachometer_file_is_named(tmp_path, record, capsys):
    argv = _diagnose(record, tmp_path)
    argv[argv.index("1300")] = str(tmp_path / "tacho.csv")
    assert f"--shaft-speed = {tmp_path / 'tacho.csv'} is neither a speed in rpm nor a tachometer file" in _cli_error(
        argv, capsys)


def test_simulate_refuses_a_folder_and_a_path_under_a_file_before_simulating(tmp_path, capsys, monkeypatch):
    simulate_module = importlib.import_module("gear_env.simulation")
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
    simulate_module = importlib.import_module("gear_env.simulation")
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
    assert f"--sampler = {bad}" in _cli_error(["sample", "--n", "1", "--seed", "0", "--sampler", str(bad), "--out",
                                               str(tmp_path / "s")], capsys)


def test_vector_env_actions_of_the_wrong_shape_are_refused():
    envs = gym.make_vec("gear_env:GearDiagnosis-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        sampler={"duration_s": 0.05, "solver": {"warmup_s": 0.05}}, observation="spectrum")
    envs.reset(seed=0)
    for actions in (np.array([1, 0, 1]), np.array([[1], [0]]), np.int64(1)):
        with pytest.raises(ValueError, match=r"actions has shape .*; this vector env takes one action per "
                                             r"sub-environment, shape \(2,\)"):
            envs.step(actions)


CLI_CASES = [
    # (argv, with FILE for an existing file, message fragment)
    (["simulate", "missing.json", "--out", "r.npz"], "SCENARIO = missing.json does not exist"),
    (["sample", "--n", "1", "--seed", "0", "--out", "FILE"], "--out = FILE is a file: give the folder"),
    (["benchmark", "--out", "FILE"], "--out = FILE is a file: give the folder"),
    (["benchmark", "--smoke", "--features", "spectrum,nosuch", "--out", "b"],
     "--features = 'spectrum,nosuch' must name features the recipe 'ood-smoke' stores: spectrum, envelope"),
    (["benchmark", "--smoke", "--full", "--out", "b"], "--full and --smoke are two presets: give one"),
    (["benchmark", "--seeds", "0", "--out", "b"], "--seeds = 0 must be 1 .. 10"),
    (["reproduce", "--out", "FILE"], "--out = FILE is a file: give the folder"),
    (["dataset", "build", "quick", "--out", "ds", "--scheduler", "abc"],
     "scheduler = 'abc' is not a reachable dask.distributed scheduler"),
    (["diagnose", "FILE", "--fs", "20000", "--teeth", "20,40", "--shaft-speed", "abc", "--model", "m"],
     "--shaft-speed = abc is neither a speed in rpm nor a tachometer file"),
]


@pytest.mark.parametrize("argv,message", CLI_CASES, ids=[" ".join(c[0][:3]) for c in CLI_CASES])
def test_cli_errors_name_the_argument(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("1.0\n2.0\n")
    assert message in _cli_error(argv, capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]  # nothing written
