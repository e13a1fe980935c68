"""Start-up: what a new process pays before its first result.

Each figure is the median over ``--repeats`` fresh processes of wall time for:
``import gear_env``; ``gear-env --help``; the first simulation (0.1 s of the
realistic default) and the first ``reset`` of ``GearDiagnosis-v0`` (SWVD),
each timed inside the child after the import, with numba's disk cache empty
(every kernel compiled) and filled (every cached kernel loaded), and the CPU
seconds (user + system) of each whole process with the cache empty: what the
first-ever compile costs. Then, from one more first env reset with the cache
empty, the CPU seconds numba's compile events give each of the kernels that
cost most (inclusive: a kernel's callees compiled into it count in it too).
The cache is a temporary ``NUMBA_CACHE_DIR``, so the user's cache is neither
used nor touched.

Run:  python benchmarks/startup.py [--repeats N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from simulator import cpu_name  # benchmarks/ is on the path when run as a script

FIRST_SIMULATION = """
import time
from gear_env import Scenario, simulate
t = time.perf_counter()
simulate(Scenario(duration_s=0.1))
print(time.perf_counter() - t)
"""

FIRST_RESET = """
import time
import gymnasium as gym
import gear_env
env = gym.make("gear_env:GearDiagnosis-v0", observation="swvd")
t = time.perf_counter()
env.reset(seed=0)
print(time.perf_counter() - t)
"""


COMPILE_BREAKDOWN = """
import json, time
from numba.core import event
seconds, stack = {}, []
class Clock(event.Listener):
    def on_start(self, ev):
        stack.append((ev.data["dispatcher"].py_func.__qualname__, time.process_time()))
    def on_end(self, ev):
        name, t = stack.pop()
        seconds[name] = seconds.get(name, 0.0) + time.process_time() - t
event.register("numba:compile", Clock())
import gymnasium as gym
import gear_env
gym.make("gear_env:GearDiagnosis-v0", observation="swvd").reset(seed=0)
print(json.dumps(seconds))
"""


def _wall(args: list[str], env: dict[str, str]) -> float:
    t = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def _inside(script: str, env: dict[str, str]) -> tuple[float, float]:
    """(the script's own timing, the whole process's CPU seconds)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return float(out.stdout.split()[-1]), cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="fresh processes per figure (median reported)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    cli = str(Path(sys.executable).with_name("gear-env"))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = os.environ | {"NUMBA_CACHE_DIR": tmp}
        results["import gear_env [s]"] = [_wall([sys.executable, "-c", "import gear_env"], env)
                                          for _ in range(args.repeats)]
        results["gear-env --help [s]"] = [_wall([cli, "--help"], env) for _ in range(args.repeats)]
        for name, script in (("first simulation", FIRST_SIMULATION), ("first env reset", FIRST_RESET)):
            cold, cold_cpu, warm = [], [], []
            for i in range(args.repeats):
                with tempfile.TemporaryDirectory() as empty:
                    wall, cpu = _inside(script, os.environ | {"NUMBA_CACHE_DIR": empty})
                cold.append(wall)
                cold_cpu.append(cpu)
                if i == 0:
                    _inside(script, env)  # fills the shared cache
                warm.append(_inside(script, env)[0])
            results[f"{name}, cache empty [s]"] = cold
            results[f"{name}, cache empty: CPU of the whole process [s]"] = cold_cpu
            results[f"{name}, cache filled [s]"] = warm
        with tempfile.TemporaryDirectory() as empty:
            out = subprocess.run([sys.executable, "-c", COMPILE_BREAKDOWN], check=True, capture_output=True,
                                 text=True, env=os.environ | {"NUMBA_CACHE_DIR": empty})
        kernels = sorted(json.loads(out.stdout.splitlines()[-1]).items(), key=lambda kv: -kv[1])
    print(f"CPU: {cpu_name()}, {os.cpu_count()} cores; "
          f"median of {args.repeats} fresh processes")
    print("| Measurement | Median [s] | Runs [s] |\n|---|---|---|")
    for name, runs in results.items():
        print(f"| {name.removesuffix(' [s]')} | {statistics.median(runs):.2f} | "
              + ", ".join(f"{r:.2f}" for r in runs) + " |")
    print("\nCompiling at a first env reset, cache empty (numba's compile events, CPU, inclusive):\n")
    print("| Kernel | CPU [s] |\n|---|---|")
    for name, seconds in kernels[:10]:
        print(f"| {name} | {seconds:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(results | {"compile CPU by kernel [s]": dict(kernels)}, indent=2))


if __name__ == "__main__":
    main()
