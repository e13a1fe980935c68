"""Speed without a tachometer: ``estimate_speed`` against the simulated pinion speed.

For the sawtooth, random and digging loads at 10 dB SNR, on the clean gearbox (``Scenario`` with the
paper's gear stage, the exact solver) and on draws of the realistic task (``ScenarioSampler`` with every
nuisance: a drawn gear stage, manufacturing errors, a faulty gear half the time, a sensor path with
resonances, pink noise, mains and spikes; the load's frequency log-uniform in 1-40 Hz), it prints the RMS
relative error [%] of the estimate

- against the reference, the simulated speed through the estimator's own low-pass
  (``band_limited(speed_rpm, fs, B)``, -6 dB at B = 8.3 Hz for the range 1000-1500 rpm), and
- against the raw simulated speed,

leaving out 0.1 s (about 1 / B) at both ends, and the time the estimate takes per second of signal. The
target is 0.2 % against the reference. Each realistic draw is listed with its load frequency (a load faster
than B moves the speed where the estimate does not claim to follow it, and its mesh lines smear) and the
number of mesh harmonics that reach ``STRONG_CONTRAST`` along the track: below 2, the estimate is ``weak``,
and the last lines compare the errors of weak tracks and the others.

Run:  python benchmarks/speed.py [--draws N] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from simulator import cpu_name  # benchmarks/ is on the path when run as a script

from gear_env import RandomLoad, SawtoothLoad, Scenario, ScenarioSampler, Sensor, simulate
from gear_env.features.speed import STRONG_CONTRAST, band_limited, estimate_speed
from gear_env.physics.loads import DiggingLoad
from gear_env.scenario import SolverSettings

FS = 20000.0
SPEED_RANGE_RPM = (1000.0, 1500.0)
MARGIN_S = 0.1
TARGET_PERCENT = 0.2
CLEAN_LOADS = {
    "sawtooth": SawtoothLoad(low_Nm=10, high_Nm=31.5, frequency_Hz=15),
    "random": RandomLoad(),
    "digging": DiggingLoad(),
}


def rms_percent(estimate: np.ndarray, reference: np.ndarray) -> float:
    cut = round(MARGIN_S * FS)
    relative = (estimate - reference)[cut:-cut] / reference[cut:-cut]
    return 100.0 * float(np.sqrt(np.mean(relative**2)))


def measure(scenario: Scenario) -> dict[str, float]:
    """Errors against the reference and the raw speed [%], seconds per second of signal, and the harmonics
    at ``STRONG_CONTRAST`` or more.

    A signal whose mesh lines the estimator finds no better than noise is refused (``ValueError``): its
    errors are then NaN, its harmonics 0, ``weak`` None, and the table says so.
    """
    response = simulate(scenario)
    start = time.perf_counter()
    try:
        est = estimate_speed(response.channel("y1"), FS, mesh_order=scenario.transmission.gearbox.pinion_teeth,
                             speed_range_rpm=SPEED_RANGE_RPM)
    except ValueError as refused:
        print(f"refused: {refused}")
        return {"reference": math.nan, "raw": math.nan, "time": (time.perf_counter() - start) / scenario.duration_s,
                "strong": 0, "weak": None}
    seconds = time.perf_counter() - start
    return {
        "reference": rms_percent(est.speed_rpm, band_limited(response.speed_rpm, FS, est.bandwidth_Hz)),
        "raw": rms_percent(est.speed_rpm, response.speed_rpm),
        "time": seconds / scenario.duration_s,
        "strong": est.strong_harmonics,
        "weak": est.weak,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=12, help="realistic draws per load family")
    parser.add_argument("--seed", type=int, default=2024, help="the realistic sampler's generator seed")
    args = parser.parse_args()

    sensor = Sensor(channels=("y1",), sample_rate_Hz=FS, snr_dB=10.0)
    clean = {name: measure(Scenario(load=load, duration_s=1.0, sensor=sensor, seed=1,
                                    solver=SolverSettings(method="exact")))
             for name, load in CLEAN_LOADS.items()}
    draws = {}
    for family in CLEAN_LOADS:
        sampler = ScenarioSampler(duration_s=1.0, load_families=(family,), snr_dB_range=(10.0, 10.0),
                                  sample_rate_Hz=FS)
        rng = np.random.default_rng(args.seed)
        scenarios = [sampler.sample(rng) for _ in range(args.draws)]
        draws[family] = [(s, measure(s)) for s in scenarios]

    bandwidth = SPEED_RANGE_RPM[0] / 120.0  # the default: half the lowest shaft frequency
    print(f"CPU: {cpu_name()}")
    print(f"estimate_speed, mesh order 20, range {SPEED_RANGE_RPM[0]:g}-{SPEED_RANGE_RPM[1]:g} rpm, B = "
          f"{bandwidth:.2f} Hz, 1 s at {FS:g} Hz, 10 dB SNR; RMS errors [%] without {MARGIN_S:g} s at each end; "
          f"target {TARGET_PERCENT:g} % against the reference")
    print()
    # "weak": yes or no for a clean signal; for a realistic family, how many of its (not refused) draws.
    print(f"{'load':<10}{'task':<26}{'vs reference %':>16}{'vs raw %':>10}{'s per s':>9}{'weak':>6}")
    for name, m in clean.items():
        print(f"{name:<10}{'clean (seed 1)':<26}{m['reference']:>16.3f}{m['raw']:>10.3f}{m['time']:>9.3f}"
              f"{'yes' if m['weak'] else 'no':>6}")
    for family, rows in draws.items():
        # A refused draw (NaN) counts as the worst.
        ref, raw = (np.nan_to_num([m[k] for _, m in rows], nan=np.inf) for k in ("reference", "raw"))
        task = f"realistic, median of {ref.size}"
        weak = sum(m["weak"] is True for _, m in rows)
        print(f"{family:<10}{task:<26}{np.median(ref):>16.3f}{np.median(raw):>10.3f}"
              f"{np.median([m['time'] for _, m in rows]):>9.3f}{weak:>6}   "
              f"{int(np.sum(ref < TARGET_PERCENT))} of {ref.size} within target")
    print()
    print("realistic draws")
    print(f"{'load':<10}{'draw':>5}{'load Hz':>9}{'fault':>15}{'vs reference %':>16}{'vs raw %':>10}"
          f"{'strong':>8}")
    for family, rows in draws.items():
        for i, (s, m) in enumerate(rows):
            fault = type(s.fault).__name__ if s.fault else "-"
            frequency = s.load.characteristic_frequency_Hz
            flag = "  faster than B" if frequency is not None and frequency > bandwidth else ""
            print(f"{family:<10}{i:>5}{frequency:>9.2f}{fault:>15}{m['reference']:>16.3f}{m['raw']:>10.3f}"
                  f"{m['strong']:>8}{flag}")
    print()
    print(f"realistic draws by track (weak: fewer than 2 harmonics at contrast >= {STRONG_CONTRAST:g}; refused "
          "ones apart)")
    every = [m for rows in draws.values() for _, m in rows]
    for label, group in (("weak", [m for m in every if m["weak"] is True]),
                         ("not weak", [m for m in every if m["weak"] is False])):
        errors = np.array([m["reference"] for m in group])
        span = f", vs reference {errors.min():.3f}-{errors.max():.3f} %" if errors.size else ""
        print(f"{label:<10}{errors.size:>3} draws, {int(np.sum(errors < TARGET_PERCENT))} within target{span}")
    print(f"{'refused':<10}{sum(m['weak'] is None for m in every):>3} draws")


if __name__ == "__main__":
    main()
