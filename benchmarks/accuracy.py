"""Accuracy of the solvers: Newmark against the exact propagation, and the exact solver against its grid.

1. For each ``max_frequency_error`` the paper's sawtooth case (0.1 s of output after 0.02 s of
   warm-up) runs with Newmark and with the exact exponential propagation; the table gives the
   relative RMS error of each bearing acceleration channel after decimation to 20 kHz.
2. The exact solver sampled at 4 x the sensor rate (its default), 8 x and 16 x against the same
   solution sampled at 64 x, healthy, cracked (severity 0.5) and with a broken tooth: the
   difference is what the output grid (cell means, droop correction, aliasing) adds.

Both with the linear mesh (``contact=False``); the contact law's accuracy is in ``benchmarks/contact.py``.

Run:  python benchmarks/accuracy.py
"""

from __future__ import annotations

import numpy as np

from gear_env import SawtoothLoad, Scenario, SolverSettings, ToothBreakage, ToothCrack, simulate
from gear_env.simulation import CHANNELS


def exact_on_grid(scenario: Scenario, factor: int) -> np.ndarray:
    """The exact solver with ``factor`` output-grid steps per sensor sample instead of 4."""
    prop = Scenario.steps_per_sample
    Scenario.steps_per_sample = property(lambda self: factor)
    try:
        return simulate(scenario).acceleration
    finally:
        Scenario.steps_per_sample = prop


def main() -> None:
    print("| max_frequency_error | internal rate [MHz] | relative RMS error " + " / ".join(CHANNELS) + " |")
    print("|---|---|---|")
    # Both solvers start static (Newmark cannot start steady): the comparison is of the integration alone.
    exact = simulate(Scenario(load=SawtoothLoad(), duration_s=0.1,
                              solver=SolverSettings(method="exact", warmup_s=0.02, start="static",
                                                    contact=False))).acceleration
    for tol in (1e-3, 3e-4, 1e-4, 5e-5, 2e-5):
        solver = SolverSettings(method="newmark", max_frequency_error=tol, warmup_s=0.02, contact=False)
        resp = simulate(Scenario(load=SawtoothLoad(), duration_s=0.1, solver=solver))
        err = np.linalg.norm(resp.acceleration - exact, axis=1) / np.linalg.norm(exact, axis=1)
        print(f"| {tol:g} | {resp.internal_rate_Hz / 1e6:.2f} | " + " / ".join(f"{e:.2%}" for e in err) + " |")

    print("\n| exact solver, sawtooth | 4 x (80 kHz, default) | 8 x | 16 x | (against 64 x, all channels) |")
    print("|---|---|---|---|---|")
    for name, fault in (("healthy", None), ("crack 0.5", ToothCrack(severity=0.5)),
                        ("broken tooth", ToothBreakage(severity=1.0))):
        s = Scenario(load=SawtoothLoad(), fault=fault, duration_s=0.1,
                     solver=SolverSettings(method="exact", warmup_s=0.02, start="static", contact=False))
        ref = exact_on_grid(s, 64)
        errs = [np.linalg.norm(exact_on_grid(s, f) - ref) / np.linalg.norm(ref) for f in (4, 8, 16)]
        print(f"| {name} | " + " | ".join(f"{e:.3%}" for e in errs) + " | |")


if __name__ == "__main__":
    main()
