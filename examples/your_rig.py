"""Your rig, end to end: describe it in a recipe, build, train, diagnose a record of it.

The README's "Your rig" section runs, in order:

    gear-env dataset build rig-32-80 --out results/rig/data
    python agents/train_classifier.py --dataset results/rig/data --feature order --out results/rig/order
    python examples/your_rig.py --out results/rig
    gear-env diagnose results/rig/record.csv.gz --fs 12797.7 --teeth 32,80 --shaft-speed results/rig/tacho.csv \
        --model results/rig/order --baseline results/rig/healthy --speed-range 1700,1850

This script stands in for the measurement: it draws a faulty scenario of the recipe's rig (its own gear
stage, errors and sensor path, as the dataset's are), simulates 2 s of it at the acquisition's calibrated rate
(12797.7 Hz: not the nominal 12800 Hz the model was trained at) and writes the accelerometer to a gzipped CSV
with a header, and the tachometer's pulse times to a CSV, as a data logger would. It also writes the
machine's healthy history: ``--healthy`` records of the same machine (its gear stage, errors and sensor path)
before the fault, at loads of its own, each with its pulse times, into ``healthy/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
from pathlib import Path

import numpy as np

from gear_env import simulate
from gear_env.data import load_recipe
from gear_env.sampler import Machine


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="results/rig", help="folder for record.csv.gz and tacho.csv")
    parser.add_argument("--fs", type=float, default=12797.7, help="the record's calibrated rate [Hz]")
    parser.add_argument("--seconds", type=float, default=2.0, help="record length [s]")
    parser.add_argument("--seed", type=int, default=2, help="which scenario is drawn")
    parser.add_argument("--healthy", type=int, default=3, help="healthy records of the same machine (1 s each)")
    args = parser.parse_args(argv)
    sampler = dataclasses.replace(load_recipe("rig-32-80").splits["test"].sampler, duration_s=args.seconds,
                                  sample_rate_Hz=args.fs, fault_probability=1.0)
    scenario = sampler.sample(np.random.default_rng(args.seed))
    response = simulate(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _write(response, out / "record.csv.gz", out / "tacho.csv")
    history = dataclasses.replace(sampler, duration_s=1.0, fault_probability=0.0)
    machine = Machine(scenario.transmission, scenario.errors, scenario.sensor.path)
    rng = np.random.default_rng([args.seed, 1])
    (out / "healthy").mkdir(exist_ok=True)
    for i in range(args.healthy):
        _write(simulate(history.sample(rng, machine)), out / "healthy" / f"healthy{i}.csv.gz")
    labels = scenario.labels
    print(f"{out / 'record.csv.gz'}: {response.time_s.size} samples at {args.fs:g} Hz, {labels['fault_type']} "
          f"(severity {labels['severity']:.2f}, {labels['fault_wheel']}), {labels['load_family']} load, "
          f"mean speed {response.speed_rpm.mean():.0f} rpm; pulses in {out / 'tacho.csv'}; {args.healthy} healthy "
          f"records of the same machine in {out / 'healthy'}")


def _write(response, record: Path, tacho: Path | None = None) -> None:
    """The y1 accelerometer as a gzipped CSV with a header, and the pulse times as a CSV, as a logger writes."""
    lines = ["y1"] + [f"{v:.6e}" for v in response.channel("y1")]
    record.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    if tacho is not None:
        np.savetxt(tacho, response.tacho_times_s, fmt="%.9f")


if __name__ == "__main__":
    main()
