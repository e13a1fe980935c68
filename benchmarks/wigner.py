"""Speed of the smoothed pseudo Wigner-Ville distribution.

Measures, in one run, for a 20,000-sample signal at 512 time points x 512
frequency bins with h = 255 and g = 63 samples (Hamming):
1. the numpy backend on one signal, single-threaded (target <= 25 ms);
2. a straightforward vectorized version (the whole (time point, lag, smoothing
   offset) kernel gathered with fancy indexing and summed), the baseline the
   issue quotes at 113 ms, checked to give the same map to 1e-10;
3. batched throughput for 64 signals: numpy, and torch on the CPU (all
   threads) and on CUDA when one is present.

Run:  python benchmarks/wigner.py [--quick] [--json PATH]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # the single-threaded numpy figure: before numpy loads
import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from gear_env.features import WignerVille  # noqa: E402

N, K, HOP, LH, LG, FS = 20000, 512, 39, 255, 63, 20000.0


def straightforward(x: np.ndarray) -> np.ndarray:
    """SPWVD by gathering z(n+u+tau) z*(n+u-tau) for every (point, lag, offset) at once."""
    h = signal.get_window("hamming", LH, fftbins=False)
    g = signal.get_window("hamming", LG, fftbins=False)
    g = g / g.sum()
    lag, m = LH // 2, LG // 2
    z = np.pad(signal.hilbert(x), lag + m)
    points = HOP // 2 + HOP * np.arange(N // HOP) + lag + m
    taus = np.arange(-lag, lag + 1)
    u = np.arange(-m, m + 1)
    idx = points[:, None, None] + u[None, None, :]
    prod = z[idx + taus[None, :, None]] * np.conj(z[idx - taus[None, :, None]])  # (points, lags, offsets)
    kern = (prod @ g) * h  # (points, lags)
    full = np.zeros((len(points), K), dtype=complex)
    full[:, taus % K] = kern
    return np.fft.fft(full, axis=-1).real.T


def best_of(fn, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and a batch of 8")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    reps, batch = (2, 8) if opts.quick else (7, 64)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(N)
    xs = rng.standard_normal((batch, N))
    settings = dict(fs_Hz=FS, n_freqs=K, hop=HOP, lag_window_length=LH, time_window_length=LG)
    wvd = WignerVille(**settings)
    res: dict = {"cpu": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(), "quick": opts.quick}

    single = best_of(lambda: wvd(x), reps)
    simple = best_of(lambda: straightforward(x), max(1, reps // 2))
    diff = np.abs(straightforward(x) - wvd.distribution(x)).max() / np.abs(wvd.distribution(x)).max()
    assert diff < 1e-10, f"the straightforward version disagrees: {diff:.3g}"
    res["numpy_single_ms"] = 1e3 * single
    res["straightforward_ms"] = 1e3 * simple
    res["straightforward_max_rel_diff"] = float(diff)
    res["numpy_batch_signals_per_s"] = batch / best_of(lambda: wvd(xs), max(1, reps // 3))

    import torch

    torch.set_num_threads(os.cpu_count() or 1)
    res["torch_threads"] = torch.get_num_threads()
    cpu = WignerVille(**settings, backend="torch", device="cpu")
    res["torch_cpu_batch_signals_per_s"] = batch / best_of(lambda: cpu(xs), max(1, reps // 3))
    if torch.cuda.is_available():
        gpu = WignerVille(**settings, backend="torch", device="cuda")
        res["torch_cuda_device"] = torch.cuda.get_device_name()
        res["torch_cuda_batch_signals_per_s"] = batch / best_of(lambda: gpu(xs), max(1, reps // 3))

    print(f"Machine: {res['cpu']}, {res['cpu_count']} CPUs; SPWVD {N} samples -> {K} x {N // HOP}, "
          f"h = {LH}, g = {LG}\n")
    print("| Measurement | Result | Target |\n|---|---|---|")
    print(f"| numpy, one signal, 1 thread | {res['numpy_single_ms']:.1f} ms | <= 25 ms |")
    print(f"| straightforward vectorized, one signal | {res['straightforward_ms']:.0f} ms (same map to "
          f"{diff:.1e}) | |")
    print(f"| numpy, batch of {batch} | {res['numpy_batch_signals_per_s']:.1f} signals/s | |")
    print(f"| torch CPU ({res['torch_threads']} threads), batch of {batch} | "
          f"{res['torch_cpu_batch_signals_per_s']:.1f} signals/s | |")
    if "torch_cuda_batch_signals_per_s" in res:
        print(f"| torch CUDA ({res['torch_cuda_device']}), batch of {batch} | "
              f"{res['torch_cuda_batch_signals_per_s']:.1f} signals/s | |")
    if opts.json:
        with open(opts.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
