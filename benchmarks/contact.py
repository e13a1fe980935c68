"""What the contact law changes, and how accurately the exact solver integrates it.

1. The paper's stage with a mesh damping ratio of 0.05 (the paper has none; the
   realistic preset draws 0.02-0.1) under a constant 20 N m, healthy and with pinion tooth 0
   broken off (severity 1), with the linear mesh (Newmark, the only route that forms its force)
   and with the contact law (the default: the exact solver), both started in their own periodic
   state: peak and RMS acceleration (channel y1), the lowest and highest mesh force, and a
   figure over one wheel revolution.
2. Accuracy on the same stage: the exact solver on its default grid against Newmark at
   max_frequency_error = 1e-6 (healthy), and against itself on an 8 x finer grid (broken tooth:
   the first 20 ms, where the impacts have not yet amplified the difference, and the RMS over 0.2 s).
3. ``--draws`` scenarios of the default realistic sampler, each simulated with the linear mesh
   and with the contact law (both exact): how far the contact law moves the signal (RMS of the
   difference over the RMS of the linear signal), how often the gears part under it and how
   often the linear mesh force pulls (Newmark, one by one).

Also times, in one run: the exact solver with the linear mesh and with the contact law (batched) and
Newmark with the contact law (one by one).

Run:  python benchmarks/contact.py [--draws N] [--out DIR]   (figure and JSON: docs/contact/)
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gear_env import (  # noqa: E402
    ConstantLoad,
    Gearbox,
    Scenario,
    ScenarioSampler,
    Sensor,
    SolverSettings,
    ToothBreakage,
    Transmission,
    simulate_batch,
)
from gear_env.scenario import Scenario as _Scenario  # noqa: E402

LINEAR = SolverSettings(method="newmark", start="steady", contact=False)
CONTACT = SolverSettings()  # the default: the exact solver with the contact law
NEWMARK_CONTACT = SolverSettings(method="newmark", start="steady")
BASE = Scenario(load=ConstantLoad(20.0), duration_s=0.2, sensor=Sensor(channels=("y1",), snr_dB=None),
                transmission=Transmission(gearbox=Gearbox(mesh_damping_ratio=0.05)))


def broken_tooth(out: Path) -> dict:
    base = BASE
    runs = {(mesh, fault is None): replace(base, fault=fault, solver=solver)
            for mesh, solver in (("linear", LINEAR), ("contact", CONTACT))
            for fault in (None, ToothBreakage(severity=1.0))}
    responses = {key: simulate_batch([s])[0] for key, s in runs.items()}
    table = {}
    for (mesh, healthy), r in responses.items():
        a = r.channel("y1")
        table[f"{mesh} {'healthy' if healthy else 'broken'}"] = {
            "peak_m_s2": float(np.abs(a).max()), "rms_m_s2": float(np.sqrt(np.mean(a**2))),
            "min_force_N": float(r.mesh_force_N.min()), "max_force_N": float(r.mesh_force_N.max())}
    fig, axes = plt.subplots(2, 2, figsize=(11, 5.5), sharex=True)
    for col, mesh in enumerate(("linear", "contact")):
        healthy, broken = responses[mesh, True], responses[mesh, False]
        z1, z2 = base.transmission.gearbox.pinion_teeth, base.transmission.gearbox.wheel_teeth
        # One revolution of the wheel from the broken tooth's first engagement after 0.05 s.
        start = np.ceil(np.interp(0.05, broken.time_s, broken.mesh_phase) / z1) * z1
        keep = (broken.mesh_phase >= start - 2) & (broken.mesh_phase < start + z2 - 2)
        t = 1e3 * (broken.time_s[keep] - broken.time_s[keep][0])
        for row, unit in enumerate(("mesh force [N]", "acceleration y1 [m/s²]")):
            ax = axes[row, col]
            for r, label, style in ((healthy, "healthy", dict(color="0.6", lw=0.7)),
                                    (broken, "pinion tooth 0 broken", dict(color="C3", lw=0.7))):
                y = r.mesh_force_N if row == 0 else r.channel("y1")
                ax.plot(t, y[keep], label=label, **style)
            ax.axhline(0.0, color="k", lw=0.4)
            ax.set_ylabel(unit)
            if row == 0:
                ax.set_title(f"{mesh} mesh" + (" (the paper's)" if mesh == "linear" else " (teeth only push)"))
            if row == 1:
                ax.set_xlabel("time over one wheel revolution [ms]")
        axes[0, col].legend(loc="upper right", fontsize=8)
    fig.suptitle("Paper's stage (mesh damping ratio 0.05), 20 N m: the linear mesh pulls and the broken tooth's "
                 "gears strike back; the contact law bounds them", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "broken_tooth.png", dpi=120)
    plt.close(fig)
    return table


def _on_grid(scenario: Scenario, factor: int) -> np.ndarray:
    """The exact solver sampled at ``factor`` internal steps per output sample."""
    prop = _Scenario.steps_per_sample
    _Scenario.steps_per_sample = property(lambda self: factor)
    try:
        return simulate_batch([scenario])[0].channel("y1")
    finally:
        _Scenario.steps_per_sample = prop


def accuracy() -> dict:
    def rel(a, b):
        return float(np.linalg.norm(a - b) / np.linalg.norm(b))

    healthy = replace(BASE, solver=CONTACT)
    reference = simulate_batch([replace(BASE, solver=replace(NEWMARK_CONTACT, max_frequency_error=1e-6))])[0]
    result = {"healthy_vs_newmark_1e-6": rel(simulate_batch([healthy])[0].channel("y1"), reference.channel("y1"))}
    broken = replace(healthy, fault=ToothBreakage(severity=1.0))
    factor = broken.steps_per_sample
    run, fine = _on_grid(broken, factor), _on_grid(broken, 8 * factor)
    early = slice(0, int(0.02 * broken.sensor.sample_rate_Hz))
    result["broken_first_20ms_vs_8x_grid"] = rel(run[early], fine[early])
    result["broken_whole_vs_8x_grid"] = rel(run, fine)
    result["broken_rms_ratio_vs_8x_grid"] = float(np.sqrt(np.mean(run**2) / np.mean(fine**2)))
    return result


def realistic_preset(draws: int) -> dict:
    sampler = ScenarioSampler()
    rng = np.random.default_rng(0)
    scenarios = [sampler.sample(rng) for _ in range(draws)]
    linear = [replace(s, solver=replace(s.solver, contact=False)) for s in scenarios]
    simulate_batch(scenarios[:2])  # compiled before timing
    simulate_batch(linear[:2])
    for s in scenarios[:2]:
        simulate_batch([replace(s, solver=replace(NEWMARK_CONTACT, warmup_s=s.solver.warmup_s))])
    seconds, runs = {}, {}
    for name, batch in (("exact_linear", linear), ("exact_contact", scenarios)):
        start = time.perf_counter()
        runs[name] = simulate_batch(batch)
        seconds[name] = time.perf_counter() - start
    # One by one: Newmark's step follows each gear stage's top mode.
    start = time.perf_counter()
    for s in scenarios:
        simulate_batch([replace(s, solver=replace(NEWMARK_CONTACT, warmup_s=s.solver.warmup_s))])
    seconds["newmark_contact"] = time.perf_counter() - start
    pulls = [simulate_batch([replace(s, solver=replace(LINEAR, warmup_s=s.solver.warmup_s))])[0].mesh_force_N.min()
             < 0.0 for s in scenarios]
    rows = []
    for s, a, b, pull in zip(scenarios, runs["exact_linear"], runs["exact_contact"], pulls, strict=True):
        x, y = a.acceleration[0], b.acceleration[0]
        rows.append({"fault": s.fault.kind if s.fault else "healthy", "linear_pulls": bool(pull),
                     "parts": bool(b.mesh_force_N.min() == 0.0),
                     "apart_fraction": float(np.mean(b.mesh_force_N == 0.0)),
                     "rms_change": float(np.sqrt(np.mean((x - y) ** 2) / np.mean(x**2))),
                     "peak_ratio": float(np.abs(y).max() / np.abs(x).max())})
    change = np.array([r["rms_change"] for r in rows])
    return {"draws": draws, "seconds": seconds, "linear_pulls": float(np.mean([r["linear_pulls"] for r in rows])),
            "contact_parts": float(np.mean([r["parts"] for r in rows])),
            "rms_change_percentiles_5_50_95": np.percentile(change, [5, 50, 95]).tolist(), "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--draws", type=int, default=32)
    parser.add_argument("--out", type=Path, default=Path("docs/contact"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"broken_tooth": broken_tooth(args.out), "accuracy": accuracy(), "realistic": realistic_preset(args.draws)}
    (args.out / "contact.json").write_text(json.dumps(result, indent=1))
    for name, row in result["broken_tooth"].items():
        print(f"{name:17s} peak {row['peak_m_s2']:9.0f} m/s²  rms {row['rms_m_s2']:8.1f} m/s²  "
              f"force {row['min_force_N']:9.0f} .. {row['max_force_N']:8.0f} N")
    acc = result["accuracy"]
    print(f"accuracy: healthy {100 * acc['healthy_vs_newmark_1e-6']:.3f} % RMS from Newmark at 1e-6; broken tooth "
          f"{100 * acc['broken_first_20ms_vs_8x_grid']:.3f} % over the first 20 ms and "
          f"{100 * acc['broken_whole_vs_8x_grid']:.1f} % over 0.2 s from an 8 x finer grid, RMS ratio "
          f"{acc['broken_rms_ratio_vs_8x_grid']:.4f}")
    real = result["realistic"]
    p5, p50, p95 = real["rms_change_percentiles_5_50_95"]
    print(f"realistic preset, {real['draws']} draws: the linear mesh pulls in {100 * real['linear_pulls']:.0f} %, "
          f"the gears part under the contact law in {100 * real['contact_parts']:.0f} %; RMS change "
          f"{100 * p5:.0f} / {100 * p50:.0f} / {100 * p95:.0f} % (5 / 50 / 95 %)")
    sec = real["seconds"]
    print(f"time for the {real['draws']} scenarios: exact linear {sec['exact_linear']:.2f} s, exact contact "
          f"{sec['exact_contact']:.2f} s ({sec['exact_contact'] / sec['exact_linear']:.1f} x), Newmark contact "
          f"{sec['newmark_contact']:.2f} s ({sec['newmark_contact'] / sec['exact_contact']:.0f} x the exact "
          "contact's)")
    print(f"figure and JSON in {args.out}/")


if __name__ == "__main__":
    main()
