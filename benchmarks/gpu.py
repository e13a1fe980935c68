"""The torch paths, on the CPU and on CUDA when one is present: the maps and the classifier's training.

One prepared script for a short check on a GPU machine; on a machine without one it measures the CPU rows
only. In one run:
1. each time-frequency map with a torch backend (``WignerVille``, ``STFT``, and the order maps
   ``OrderSTFT`` and ``OrderWignerVille``, whose order tracking runs on the CPU either way) on a batch of
   signals: numpy backend, torch on the CPU (all threads), torch on CUDA; signals/s, and the largest
   difference of each torch map from the numpy one relative to its peak;
2. ``FeatureClassifier`` training steps (forward, backward, Adam) on SWVD-sized inputs: samples/s on the CPU
   and on CUDA.

Run:  python benchmarks/gpu.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from simulator import cpu_name  # benchmarks/ is on the path when run as a script

from gear_env.features import STFT, OrderSTFT, OrderWignerVille, WignerVille

FS, N = 20000.0, 10000  # 0.5 s windows of the default task


def best_of(fn, args: tuple, reps: int) -> float:
    """The fastest of ``reps`` calls of fn(*args) [s], after one that warms it (compiles, loads CUDA kernels)."""
    fn(*args)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return min(times)


def shaft_signals(batch: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Mesh-like signals at a speed of 25 +- 3 rev/s (20 teeth) and their once-per-revolution pulses."""
    t = np.arange(N) / FS
    theta = 25.0 * t + (3.0 / (2 * np.pi * 2.0)) * (1 - np.cos(2 * np.pi * 2.0 * t))  # rev
    pulses = np.interp(np.arange(1, int(theta[-1])), theta, t)
    x = np.sin(2 * np.pi * 20 * theta)[None] * (1 + 0.2 * rng.standard_normal((batch, 1)))
    return x + 0.3 * rng.standard_normal((batch, N)), pulses


def maps(batch: int, reps: int, devices: list[str]) -> list[dict]:
    rng = np.random.default_rng(0)
    x, pulses = shaft_signals(batch, rng)
    cases = [
        ("SWVD", lambda **kw: WignerVille(fs_Hz=FS, n_freqs=256, hop=40, **kw), False),
        ("STFT", lambda **kw: STFT(fs_Hz=FS, window_length=512, hop=64, scale="linear", **kw), False),
        ("order STFT", lambda **kw: OrderSTFT(samples_per_rev=256, revolutions=8, window_length=256, hop=64,
                                              scale="linear", **kw), True),
        ("order SWVD", lambda **kw: OrderWignerVille(samples_per_rev=256, revolutions=8, n_freqs=128, hop=32,
                                                     lag_window_length=127, time_window_length=31, **kw), True),
    ]
    rows = []
    for name, make, angle in cases:
        args = (x, FS, pulses) if angle else (x,)
        ref = make()(*args).values
        row = {"map": name, "batch": batch, "numpy_signals_per_s": batch / best_of(make(), args, reps)}
        for dev in devices:
            extractor = make(backend="torch", device=dev)
            row[f"torch_{dev}_signals_per_s"] = batch / best_of(extractor, args, reps)
            row[f"torch_{dev}_max_rel_diff"] = float(np.abs(extractor(*args).values - ref).max() / np.abs(ref).max())
        rows.append(row)
    return rows


def training(batch: int, steps: int, devices: list[str]) -> dict:
    import torch

    from gear_env.learn.models import FeatureClassifier

    out = {}
    for dev in devices:
        torch.manual_seed(0)
        model = FeatureClassifier((1, 256, 250), 2).to(dev)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        xb = torch.randn(batch, 1, 256, 250, device=dev)
        yb = torch.randint(0, 2, (batch,), device=dev)
        out[f"{dev}_samples_per_s"] = batch * steps / best_of(_train_steps, (model, opt, xb, yb, steps, dev), 2)
    return out


def _train_steps(model, opt, xb, yb, steps: int, dev: str) -> None:
    import torch

    for _ in range(steps):
        opt.zero_grad()
        torch.nn.functional.cross_entropy(model(xb), yb).backward()
        opt.step()
    if dev == "cuda":
        torch.cuda.synchronize()  # the steps are queued: time them done


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a batch of 8, fewer repetitions")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    import torch

    torch.set_num_threads(os.cpu_count() or 1)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    batch, reps = (8, 1) if opts.quick else (32, 3)
    res = {"cpu": cpu_name(), "cpu_count": os.cpu_count(),
           "torch_threads": torch.get_num_threads(), "quick": opts.quick,
           "cuda": torch.cuda.get_device_name() if "cuda" in devices else None,
           "maps": maps(batch, reps, devices), "training": training(16 if opts.quick else 32, 2, devices)}
    print(f"Machine: {res['cpu']}, {res['cpu_count']} CPUs, torch on {res['torch_threads']} threads; "
          f"CUDA: {res['cuda'] or 'none'}. Signals of {N} samples at {FS:g} Hz, batch of {batch}.\n")
    head = "| Map | numpy | " + " | ".join(f"torch {d}" for d in devices) + " |"
    print(head + "\n|" + "---|" * (2 + len(devices)))
    for row in res["maps"]:
        cells = [f"{row['numpy_signals_per_s']:.1f} signals/s"] + [
            f"{row[f'torch_{d}_signals_per_s']:.1f} signals/s ({row[f'torch_{d}_max_rel_diff']:.1e} off)"
            for d in devices]
        print(f"| {row['map']} | " + " | ".join(cells) + " |")
    print("\n| Classifier training, input (1, 256, 250) | " + " | ".join(devices) + " |\n|"
          + "---|" * (1 + len(devices)))
    print("| samples/s | " + " | ".join(f"{res['training'][f'{d}_samples_per_s']:.0f}" for d in devices) + " |")
    if opts.json:
        with open(opts.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
