"""Dataset build speed.

Measures, in one run:
1. samples per second building the ``quick`` recipe with all cores (after the
   workers' start-up, which is reported separately);
2. the wall time to build N samples (default 10,000) of 0.5 s with SWVD, STFT
   and spectrum features stored (target: at most 5 minutes on 2 cores), from a
   recipe written next to the output (printed, so the figure can be rebuilt).

Run:  python benchmarks/datasets.py [--samples N] [--workers W] [--out DIR] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from gear_env.data import build_dataset

ROOT = Path(__file__).resolve().parents[1]

LARGE = """name = "benchmark-{n}"
seed = 1
chunk_size = 32
store_signals = false

[sampler]
duration_s = 0.5

[sampler.solver]
method = "exact"
warmup_s = 0.05

[splits.train]
size = {n}

[features.spectrum]
kind = "spectrum"
segment_length = 2048
band_Hz = [0.0, 8000.0]

[features.stft]
kind = "stft"
window_length = 512
hop = 128
band_Hz = [0.0, 8000.0]

[features.swvd]
kind = "swvd"
n_freqs = 256
hop = 80
band_Hz = [0.0, 8000.0]
"""


def timed_build(recipe: Path, out: Path, workers: int) -> tuple[float, float]:
    """(wall seconds of the whole build, seconds until the first chunk was written)."""
    first: list[float] = []
    t0 = time.perf_counter()

    def progress(done: int, total: int) -> None:
        if done and not first:
            first.append(time.perf_counter() - t0)

    build_dataset(recipe, out, workers=workers, progress=progress)
    return time.perf_counter() - t0, first[0] if first else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000, help="size of the large build (default 10,000)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="worker processes (default: all cores)")
    parser.add_argument("--out", help="folder for the datasets (default: a temporary one, removed)")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    opts = parser.parse_args()
    base = Path(opts.out) if opts.out else Path(tempfile.mkdtemp(prefix="gear-env-bench-"))
    base.mkdir(parents=True, exist_ok=True)
    res = {"cpu_count": os.cpu_count(), "workers": opts.workers}
    try:
        wall, first = timed_build(ROOT / "datasets" / "quick.toml", base / "quick", opts.workers)
        n_quick = 80
        res["quick"] = {"samples": n_quick, "wall_s": wall, "startup_s": first,
                        "samples_per_s": n_quick / wall, "samples_per_s_after_startup": (n_quick - 8) / (wall - first)}
        recipe = base / f"benchmark-{opts.samples}.toml"
        recipe.write_text(LARGE.format(n=opts.samples))
        wall, first = timed_build(recipe, base / "large", opts.workers)
        res["large"] = {"samples": opts.samples, "duration_s": 0.5, "wall_s": wall, "startup_s": first,
                        "samples_per_s": opts.samples / wall, "recipe": recipe.read_text()}
    finally:
        if not opts.out:
            shutil.rmtree(base, ignore_errors=True)
    q, big = res["quick"], res["large"]
    print(f"Workers: {opts.workers} on {os.cpu_count()} CPUs\n")
    print("| Measurement | Result | Target |\n|---|---|---|")
    print(f"| quick recipe (80 x 0.25 s, 5 features + signals) | {q['samples_per_s']:.1f} samples/s overall, "
          f"{q['samples_per_s_after_startup']:.1f} after the workers' {q['startup_s']:.1f} s start-up | |")
    print(f"| {big['samples']:,} samples of 0.5 s (SWVD, STFT, spectrum) | {big['wall_s'] / 60:.2f} min "
          f"({big['samples_per_s']:.1f} samples/s) | <= 5 min for 10,000 |")
    if opts.json:
        Path(opts.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
