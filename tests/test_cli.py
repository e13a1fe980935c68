import json

import pytest

from gear_env.cli import main


def test_reproduce_quick_writes_figures_and_summary(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--quick"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("motor.full_load_torque_Nm", "motor.starting_torque_Nm", "motor.breakdown_torque_Nm",
                "sawtooth.mean_speed_rpm", "sawtooth.min_speed_rpm", "sawtooth.max_speed_rpm",
                "sawtooth.mean_mesh_frequency_Hz", "eigenfrequencies_Hz", "paper.eigenfrequencies_Hz"):
        assert key in summary
    assert abs(summary["sawtooth.mean_speed_rpm"] - 1306) < 5
    assert len(summary["eigenfrequencies_Hz"]) == 8
    for name in ("fig05_motor_characteristic", "fig06_07_load_speed", "fig08_mesh_stiffness",
                 "fig09_pinion_bearing", "fig10_wheel_bearing", "fig11_12_stft", "fig13_14_swvd",
                 "fig15_swvd_zoom_3fgm", "load_profiles", "fault_stiffness", "coupled_vs_quasi_static"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    lo, hi = summary["swvd.band_Hz"]
    assert lo <= summary["swvd.ridge_min_Hz"] <= summary["swvd.ridge_max_Hz"] <= hi
    assert 0.04 < summary["swvd.ridge_period_s"] < 0.1  # 0.2 s (3 load periods) resolves 1/15 s only coarsely
    assert 0.0 <= summary["swvd.ridge_on_expected_fraction"] <= 1.0
    assert "sawtooth.mean_speed_rpm" in capsys.readouterr().out


def test_errors_are_one_line_not_a_traceback(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["reproduce", "--out", str(target / "sub"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gear-env: error:") and "Traceback" not in err


def test_sample_then_simulate_round_trip(tmp_path, capsys):
    import numpy as np
    import pytest

    from gear_env import Scenario, ScenarioSampler, simulate

    assert main(["sample", "--n", "3", "--seed", "4", "--out", str(tmp_path / "a")]) == 0
    assert main(["sample", "--n", "3", "--seed", "4", "--out", str(tmp_path / "b")]) == 0
    files = sorted((tmp_path / "a").glob("scenario_*.json"))
    assert [f.name for f in files] == ["scenario_00000.json", "scenario_00001.json", "scenario_00002.json"]
    assert all(f.read_text() == (tmp_path / "b" / f.name).read_text() for f in files)
    rng = np.random.default_rng(4)
    assert Scenario.from_json(files[1].read_text()) == [ScenarioSampler().sample(rng) for _ in range(2)][1]

    # A short scenario to simulate: shorten a sampled one.
    sc = Scenario.from_json(files[0].read_text())
    short = tmp_path / "short.json"
    data = json.loads(sc.to_json())
    data["duration_s"] = 0.02
    data["solver"]["warmup_s"] = 0.05  # what the sensor path's resonances need
    short.write_text(json.dumps(data))
    out = tmp_path / "run" / "r.npz"
    assert main(["simulate", str(short), "--out", str(out)]) == 0
    d = np.load(out)
    expected = simulate(Scenario.from_json(short.read_text()))
    np.testing.assert_array_equal(d["acceleration"], expected.acceleration)
    np.testing.assert_array_equal(d["tacho_times_s"], expected.tacho_times_s)
    assert Scenario.from_json(str(d["scenario_json"])) == expected.scenario
    assert json.loads(str(d["labels_json"])) == expected.scenario.labels
    assert list(d["channels"]) == list(expected.scenario.sensor.channels)
    assert [p.name for p in out.parent.iterdir()] == ["r.npz"]  # no temporary file left behind
    # The package's own NPZ is a record: its channels by name, at its rate (stored; from the time axis in a
    # file written before the rate was).
    from gear_env.records import read_record

    rec = read_record(out)
    assert rec.names == expected.scenario.sensor.channels and rec.sample_rate_Hz == float(d["sample_rate_Hz"]) == 20000
    np.testing.assert_array_equal(rec.channel("y1"), expected.channel("y1"))
    np.savez(tmp_path / "old.npz", **{k: d[k] for k in d.files if k != "sample_rate_Hz"})
    assert read_record(tmp_path / "old.npz").sample_rate_Hz == pytest.approx(20000.0, rel=1e-9)
    capsys.readouterr()

    bad = tmp_path / "bad.json"
    data["load"]["kind"] = "earthquake"
    bad.write_text(json.dumps(data))
    assert main(["simulate", str(bad), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "Scenario.load.kind = 'earthquake' must be one of" in err and "Traceback" not in err
    assert not (tmp_path / "x.npz").exists()
    assert main(["sample", "--n", "0", "--seed", "1", "--out", str(tmp_path / "c")]) == 2
    assert "--n = 0 must be >= 1" in capsys.readouterr().err
    sampler = tmp_path / "sampler.json"
    sampler.write_text(json.dumps({"load_families": ["sine"], "fault_probability": 2.0}))
    assert main(["sample", "--n", "1", "--seed", "1", "--out", str(tmp_path / "d"), "--sampler", str(sampler)]) == 2
    assert "ScenarioSampler.fault_probability = 2.0 is outside" in capsys.readouterr().err
    for command in ("simulate", "sample"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "examples:" in capsys.readouterr().out


def test_import_and_help_load_no_heavy_layer():
    """``import gear_env`` and ``gear-env --help`` (in a fresh process) load neither torch, SB3, dask, zarr,
    matplotlib, nor even numba, scipy or the physics: each is imported where it is used."""
    import subprocess
    import sys

    heavy = ("torch", "stable_baselines3", "dask", "distributed", "zarr", "matplotlib", "numba", "scipy",
             "gear_env.physics", "gear_env.envs")
    code = ("import sys, contextlib, io\nimport gear_env\nfrom gear_env.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n    main(['--help'])\n"
            f"print([m for m in {heavy!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.strip() == "[]", out


def test_the_package_names_load_on_first_use():
    """The lazy names are the real objects, ``simulate`` stays the function once its module is imported, and a
    misspelt name is an AttributeError (``import gear_env`` loads them on first use)."""
    import importlib
    import subprocess
    import sys

    import gear_env

    module = importlib.import_module("gear_env.simulation")
    assert gear_env.simulate is module.simulate and callable(gear_env.simulate)
    assert {"simulate", "ScenarioSampler", "ToothCrack"} <= set(dir(gear_env)) and gear_env.__all__ == sorted(
        gear_env.__all__)
    for name in gear_env.__all__:
        assert getattr(gear_env, name).__name__ == name
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        gear_env.simulat  # noqa: B018
    code = "import gear_env.simulation, gear_env\nfrom gear_env import simulate\nprint(callable(simulate))"
    assert subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout == "True\n"
