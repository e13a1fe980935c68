"""What the contact law changes: a broken tooth's mesh force and acceleration, and the realistic preset.

1. The paper's stage with a mesh damping ratio of 0.05 (the paper has none; the
   realistic preset draws 0.02-0.1) under a constant 20 N m, healthy and with pinion tooth 0
   broken off (severity 1), with the linear mesh and with the contact law
   (``SolverSettings(method="newmark", contact=True)``), both started in the
   linear mesh's periodic state: peak and RMS acceleration (channel y1), the
   lowest and highest mesh force, and a figure over one wheel revolution.
2. ``--draws`` scenarios of the default realistic sampler, each simulated with
   the linear mesh and with the contact law: how often the linear mesh force
   pulls, and how far the contact law moves the signal (RMS of the difference
   over the RMS of the linear signal).

Also times the three routes over the draws in one run (the exact solver batched, Newmark one by one).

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

LINEAR = SolverSettings(method="newmark", start="steady")
CONTACT = replace(LINEAR, contact=True)


def broken_tooth(out: Path) -> dict:
    base = Scenario(load=ConstantLoad(20.0), duration_s=0.2, sensor=Sensor(channels=("y1",), snr_dB=None),
                    transmission=Transmission(gearbox=Gearbox(mesh_damping_ratio=0.05)))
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


def realistic_preset(draws: int) -> dict:
    sampler = ScenarioSampler()
    rng = np.random.default_rng(0)
    scenarios = [sampler.sample(rng) for _ in range(draws)]
    # One by one: Newmark's step follows each gear stage's top mode. Both with Newmark, so the difference is
    # the mesh law's alone; the exact solver (the linear mesh, the preset's default) timed beside them.
    simulate_batch(scenarios[:2])  # compiled before timing
    for s in scenarios[:2]:
        simulate_batch([replace(s, solver=replace(CONTACT, warmup_s=s.solver.warmup_s))])
    seconds, runs = {}, {}
    for name, solver in (("exact_linear", None), ("newmark_linear", LINEAR), ("newmark_contact", CONTACT)):
        start = time.perf_counter()
        if solver is None:
            runs[name] = simulate_batch(scenarios)
        else:
            runs[name] = [simulate_batch([replace(s, solver=replace(solver, warmup_s=s.solver.warmup_s))])[0]
                          for s in scenarios]
        seconds[name] = time.perf_counter() - start
    linear, contact = runs["newmark_linear"], runs["newmark_contact"]
    rows = []
    for s, a, b in zip(scenarios, linear, contact, strict=True):
        x, y = a.acceleration[0], b.acceleration[0]
        rows.append({"fault": s.fault.kind if s.fault else "healthy",
                     "linear_pulls": bool(a.mesh_force_N.min() < 0.0),
                     "parts": bool(b.mesh_force_N.min() == 0.0),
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
    result = {"broken_tooth": broken_tooth(args.out), "realistic": realistic_preset(args.draws)}
    (args.out / "contact.json").write_text(json.dumps(result, indent=1))
    for name, row in result["broken_tooth"].items():
        print(f"{name:17s} peak {row['peak_m_s2']:9.0f} m/s²  rms {row['rms_m_s2']:8.1f} m/s²  "
              f"force {row['min_force_N']:9.0f} .. {row['max_force_N']:8.0f} N")
    real = result["realistic"]
    p5, p50, p95 = real["rms_change_percentiles_5_50_95"]
    print(f"realistic preset, {real['draws']} draws: the linear mesh pulls in {100 * real['linear_pulls']:.0f} %, "
          f"the gears part under the contact law in {100 * real['contact_parts']:.0f} %; RMS change "
          f"{100 * p5:.0f} / {100 * p50:.0f} / {100 * p95:.0f} % (5 / 50 / 95 %)")
    sec = real["seconds"]
    print(f"time for the {real['draws']} scenarios: exact (linear) {sec['exact_linear']:.2f} s, Newmark linear "
          f"{sec['newmark_linear']:.2f} s, Newmark contact {sec['newmark_contact']:.2f} s "
          f"({sec['newmark_contact'] / sec['exact_linear']:.0f} x the exact solver's)")
    print(f"figure and JSON in {args.out}/")


if __name__ == "__main__":
    main()
