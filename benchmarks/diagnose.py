"""How long `gear-env diagnose` takes on a 10 s, 4-channel record, once the kernels are compiled.

Builds the quick recipe, trains a 1-epoch model per feature (the speed does not depend on the weights),
simulates 10 s of a realistic scenario on the four bearing channels (x1, y1, x2, y2) at 20 kHz and writes it as
a CSV.gz with a header and a tachometer CSV. Then, per model, the median of 3 runs of:

- ``library``: ``read_record`` + ``diagnose`` in this process (what a script pays);
- ``CLI``: ``gear-env diagnose record.csv.gz --channel all ...`` in a fresh process (what a user pays:
  Python, imports, kernels loaded from the cache, the record read, 4 x 40 windows featurized and classified).

Run:  python benchmarks/diagnose.py [--out DIR]
"""

from __future__ import annotations

import argparse
import gzip
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from simulator import cpu_name  # benchmarks/ is on the path when run as a script

from gear_env import ScenarioSampler, simulate
from gear_env.data import build_dataset
from gear_env.diagnose import diagnose
from gear_env.learn import save_model, train_classifier
from gear_env.records import read_record

FEATURES = ("spectrum", "swvd", "order", "order_swvd", "envelope_order", "indicators")


def _median_s(run, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="results/bench-diagnose", help="working folder")
    args = parser.parse_args()
    out = Path(args.out)
    store = build_dataset("quick", out / "data")
    assert store.manifest["complete"]
    sampler = ScenarioSampler(duration_s=10.0, channels=("x1", "y1", "x2", "y2"), fault_probability=1.0)
    response = simulate(sampler.sample(np.random.default_rng(0)))
    lines = ["x1,y1,x2,y2"] + [",".join(f"{v:.6e}" for v in row) for row in response.acceleration.T]
    record = out / "record.csv.gz"
    record.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    tacho = out / "tacho.csv"
    np.savetxt(tacho, response.tacho_times_s, fmt="%.9f")
    print(f"CPU: {cpu_name()}; record: 10 s x 4 channels at 20 kHz, {record.stat().st_size / 1e6:.1f} MB gzipped CSV")
    print("| model | library (read + diagnose) | CLI (fresh process) | windows |")
    print("|---|---|---|---|")
    for feature in FEATURES:
        model, rec = train_classifier(out / "data", feature, epochs=1)
        save_model(model, out / "models" / feature, rec)
        speed = {"shaft_speed": read_record(tacho).data[:, 0]}

        def library(feature=feature, speed=speed):
            return diagnose(read_record(record, channels=None), teeth=(20, 40), model_dir=out / "models" / feature,
                            fs_Hz=20000.0, channels=None, **speed)

        result = library()
        cli = [sys.executable, "-m", "gear_env.cli", "diagnose", str(record), "--fs", "20000", "--teeth", "20,40",
               "--channel", "all", "--shaft-speed", str(tacho), "--model", str(out / "models" / feature)]
        t_lib = _median_s(library)
        t_cli = _median_s(lambda cli=cli: subprocess.run(cli, check=True, capture_output=True))
        windows = sum(len(c["windows"]) for c in result["channels"].values())
        print(f"| {feature} | {t_lib:.2f} s | {t_cli:.2f} s | {windows} |")


if __name__ == "__main__":
    main()
