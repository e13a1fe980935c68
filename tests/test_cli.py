import json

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
                 "fig09_pinion_bearing", "fig10_wheel_bearing"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert "sawtooth.mean_speed_rpm" in capsys.readouterr().out


def test_errors_are_one_line_not_a_traceback(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["reproduce", "--out", str(target / "sub"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gear-env: error:") and "Traceback" not in err
