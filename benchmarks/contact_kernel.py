"""Nanoseconds per step of the exact solver's kernels on the realistic default, contact law against linear mesh.

Draws ``--draws`` scenarios of the default ``ScenarioSampler`` (0.5 s windows) and simulates each alone,
with the contact law (the default) and with the linear mesh (``contact=False``), alternating, twice; the
kernel calls (``ContactSystems.propagate``, ``ExactSystems.propagate``, the steady search's included) are
timed and their steps counted, and the better of the two passes is reported, so that the shared machine's
drifts hit both kernels alike. One scenario per call: one thread, no parallel speed-up in the figure.

Run:  python benchmarks/contact_kernel.py [--draws N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from gear_env import ScenarioSampler, simulate_batch
from gear_env.physics.exact import ExactSystems
from gear_env.physics.exact_contact import ContactSystems


def timed(cls) -> dict:
    """Wrap ``cls.propagate`` to add up its wall time and its steps (scenarios x steps)."""
    totals = {"s": 0.0, "steps": 0}
    inner = cls.propagate

    def propagate(self, steps, phase, *args):
        t = time.perf_counter()
        result = inner(self, steps, phase, *args)
        totals["s"] += time.perf_counter() - t
        totals["steps"] += steps.size * phase.shape[0]
        return result

    cls.propagate = propagate
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=24, help="scenarios of the default sampler")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    rng = np.random.default_rng(11)
    contact = [ScenarioSampler().sample(rng) for _ in range(opts.draws)]
    linear = [replace(s, solver=replace(s.solver, contact=False)) for s in contact]
    clocks = {"contact": timed(ContactSystems), "linear": timed(ExactSystems)}
    for s in contact[:2] + linear[:2]:  # compile, or load from the cache
        simulate_batch([s])
    best = {"contact": np.inf, "linear": np.inf}
    for _ in range(2):
        for name, runs in (("contact", contact), ("linear", linear)):
            clock = clocks[name]
            clock["s"], clock["steps"] = 0.0, 0
            for s in runs:
                simulate_batch([s])
            best[name] = min(best[name], 1e9 * clock["s"] / clock["steps"])
    res = {"cpu_count": os.cpu_count(), "draws": opts.draws, "ns_per_step": best,
           "contact_over_linear": best["contact"] / best["linear"]}
    print(f"{opts.draws} draws of the default sampler, one scenario per call\n")
    print("| Kernel | ns per step |\n|---|---|")
    print(f"| exact solver, contact law (the default) | {best['contact']:.0f} |")
    print(f"| exact solver, linear mesh | {best['linear']:.0f} |")
    print(f"| contact / linear | {res['contact_over_linear']:.2f} |")
    if opts.json:
        Path(opts.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
