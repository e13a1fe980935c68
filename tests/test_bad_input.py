"""Bad input gets one clear ValueError naming the parameter, the value and what is allowed (table-driven)."""

import pytest

from gear_env import Gearbox, Scenario, SolverSettings, Transmission, Wear, simulate_batch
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
