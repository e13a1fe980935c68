"""Accuracy of Newmark against the exact propagation, per accuracy criterion.

For each ``max_frequency_error`` the paper's sawtooth case (0.1 s of output
after 0.02 s of warm-up) runs with Newmark and with the exact exponential
propagation on the same grid; the table gives the relative RMS error of each
bearing acceleration channel after decimation to 20 kHz.

Run:  python benchmarks/accuracy.py
"""

from __future__ import annotations

import numpy as np

from gear_env import SawtoothLoad, Scenario, SolverSettings, simulate
from gear_env.simulate import CHANNELS


def main() -> None:
    print("| max_frequency_error | internal rate [MHz] | relative RMS error " + " / ".join(CHANNELS) + " |")
    print("|---|---|---|")
    for tol in (1e-3, 3e-4, 1e-4, 5e-5, 2e-5):
        acc = {}
        for method in ("newmark", "exact"):
            solver = SolverSettings(method=method, max_frequency_error=tol, warmup_s=0.02)
            resp = simulate(Scenario(load=SawtoothLoad(), duration_s=0.1, solver=solver))
            acc[method] = resp.acceleration
        err = np.linalg.norm(acc["newmark"] - acc["exact"], axis=1) / np.linalg.norm(acc["exact"], axis=1)
        print(f"| {tol:g} | {resp.internal_rate_Hz / 1e6:.2f} | " + " / ".join(f"{e:.2%}" for e in err) + " |")


if __name__ == "__main__":
    main()
