"""Building a dataset: chunks computed in parallel (locally or on Dask), written to a Zarr store.

Each chunk (``chunk_size`` consecutive samples of a split) is drawn from a
Generator seeded by the recipe seed, the split and the chunk index only, then
simulated as one batch and turned into features: the data are identical
whatever the number of workers, the scheduler or the order chunks finish in.
Workers compute; this process writes (so a remote cluster needs no shared
file system). A chunk counts as written only once its flag in the store is
set, after its arrays (Zarr writes each file atomically): an interrupted build
resumes with the chunks not flagged and rewrites any it had begun.

Before anything is written, the build is estimated (``estimate_build``: CPU
time, disk, one chunk's memory) and refused past its budgets: more CPU-hours
than ``max_cpu_hours``, more bytes than the disk has free, more memory per
chunk and worker than the machine has available. SIGTERM and SIGINT stop
the build cleanly: its workers are terminated, the chunks written so far kept
for the rerun to resume from.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import datetime
import json
import math
import multiprocessing
import os
import shutil
import signal
import socket
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gear_env.data.recipe import Recipe, load_recipe, parse_recipe
from gear_env.data.store import (
    LABEL_FIELDS,
    Store,
    probe_feature_seconds,
    probe_shapes,
    recover_swap,
    tacho_capacity,
)
from gear_env.detectability import detectability_dB
from gear_env.features import featurize
from gear_env.physics.kernels import compile_before_workers
from gear_env.simulation import simulate_batch

__all__ = ["MAX_CPU_HOURS", "SIMULATION_CPU_SECONDS_PER_SAMPLE", "WINDOW_CPU_SECONDS", "build_dataset",
           "compute_chunk", "estimate_build"]

SIMULATION_CPU_SECONDS_PER_SAMPLE = 1.55e-6
WINDOW_CPU_SECONDS = 8e-3
"""A window's simulation, its paired detectability run included, costs WINDOW_CPU_SECONDS plus
SIMULATION_CPU_SECONDS_PER_SAMPLE per sample simulated (warm-up included): a line fitted to the default task's
windows of 0.1-2 s at 20 kHz (15-72 ms each), one thread of an AMD EPYC with compiled kernels. The features'
cost is timed on the recipe's own probe window (``probe_feature_seconds``). A rough figure for the estimate:
gearboxes, faults and CPUs (3-5x apart) vary it."""

MAX_CPU_HOURS = 1000.0
"""The default budget of a build in CPU-hours (``build_dataset(max_cpu_hours=)``, ``--max-cpu-hours``)."""

_RESPONSE_ARRAYS = 6
"""Float64 arrays a response holds per sample besides the channels (time, load, torque, speed, phase,
stiffness): what a chunk's simulation keeps in memory."""


def compute_chunk(recipe_text: str, split: str, chunk: int) -> dict[str, np.ndarray | list]:
    """All arrays of one chunk (a top-level function: it travels to worker processes)."""
    recipe = parse_recipe(recipe_text)
    spec = recipe.splits[split]
    start = chunk * recipe.chunk_size
    count = min(recipe.chunk_size, spec.size - start)
    rng = np.random.default_rng(recipe.chunk_seed(split, chunk))
    if recipe.machines is None:
        scenarios = [spec.sampler.sample(rng) for _ in range(count)]
        history = {"machine": -1, "baseline": False}
        extra = [history] * count
    else:  # one chunk, one machine: its healthy history first, then its later windows
        machine = spec.sampler.machine(int(rng.integers(2**63)))
        k = recipe.machines.baseline_windows
        scenarios = ([spec.baseline_sampler.sample(rng, machine) for _ in range(k)]
                     + [spec.sampler.sample(rng, machine) for _ in range(count - k)])
        if recipe.machines.shared_fault:  # one condition at several loads (the rng is drawn as without it)
            scenarios[k:] = [dataclasses.replace(s, fault=scenarios[k].fault) for s in scenarios[k:]]
        extra = [{"machine": chunk, "baseline": i < k} for i in range(count)]
    responses = simulate_batch(scenarios)
    signals = np.stack([r.acceleration for r in responses])
    visible = detectability_dB(scenarios, responses)
    out: dict[str, np.ndarray | list] = {
        "scenario": [s.to_json(indent=None) for s in scenarios],
        "labels": [s.labels | {"detectability_dB": float(d)} | e
                   for s, d, e in zip(scenarios, visible, extra, strict=True)],
    }
    if recipe.store_signals:
        out["signals"] = signals.astype(np.float32)
        tacho = np.full((count, tacho_capacity(spec.sampler)), np.nan)
        for i, r in enumerate(responses):
            tacho[i, : r.tacho_times_s.size] = r.tacho_times_s
        out["tacho"] = tacho
    features = featurize(recipe.features, signals, spec.sampler.sample_rate_Hz, [r.tacho_times_s for r in responses])
    out.update({f"features/{name}": f.values for name, f in features.items()})
    return out


def _init_worker() -> None:
    # One numba thread per worker process: the processes already use the cores.
    import numba

    from gear_env.physics.kernels import quiet_worker

    numba.set_num_threads(1)
    quiet_worker()
    # Ctrl-C reaches the whole process group: the parent stops the workers (``_stop``), they do not each
    # print a KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def estimate_build(recipe: Recipe, workers: int = 1) -> dict[str, float]:
    """What building ``recipe`` takes: ``windows``, ``cpu_hours`` (the simulation at ``WINDOW_CPU_SECONDS`` and
    ``SIMULATION_CPU_SECONDS_PER_SAMPLE``, the features as timed on the probe),
    ``disk_bytes`` (the arrays uncompressed: float data barely compresses) and ``memory_bytes`` (one
    chunk's simulated responses and features, times ``workers``)."""
    shapes = probe_shapes(recipe)
    feature_s = probe_feature_seconds(recipe)
    feature_values = sum(math.prod(shape) for shape, _ in shapes.values())
    windows = cpu_s = disk = chunk = 0.0
    for spec in recipe.splits.values():
        s = spec.sampler
        n = s.duration_s * s.sample_rate_Hz
        simulated = (s.duration_s + s.solver.warmup_s) * s.sample_rate_Hz
        per_window = 4 * feature_values + 8 * len(LABEL_FIELDS) + 4096  # features, labels, scenario JSON
        if recipe.store_signals:
            per_window += 4 * len(s.channels) * n + 8 * tacho_capacity(s)
        windows += spec.size
        cpu_s += spec.size * (WINDOW_CPU_SECONDS + simulated * SIMULATION_CPU_SECONDS_PER_SAMPLE + feature_s)
        disk += spec.size * per_window
        chunk = max(chunk, recipe.chunk_size * 8 * (simulated * (len(s.channels) + _RESPONSE_ARRAYS)
                                                    + feature_values))
    return {"windows": windows, "cpu_hours": cpu_s / 3600, "disk_bytes": disk, "memory_bytes": chunk * workers}


def _check_budget(recipe: Recipe, out: Path, workers: int | None, scheduler: str | None,
                  max_cpu_hours: float) -> str:
    """The estimate as a line to show, or a ``ValueError`` with it for a build past a budget (nothing is
    written yet)."""
    workers = workers or (1 if scheduler else os.cpu_count() or 1)
    e = estimate_build(recipe, workers)
    size = f"{e['windows']:.0f} windows" if e["windows"] < 1e7 else f"{e['windows']:.3g} windows"
    if e["cpu_hours"] > max_cpu_hours:
        raise ValueError(f"{recipe.name}: {size} would take about {e['cpu_hours']:.3g} CPU-hours, past the budget of "
                         f"{max_cpu_hours:g} (max_cpu_hours, --max-cpu-hours): shrink the splits, or raise the budget "
                         "if you mean it")
    where = next(p for p in (out, *out.parents) if p.exists())
    free = shutil.disk_usage(where).free
    if e["disk_bytes"] > free:
        raise ValueError(f"{recipe.name}: {size} take about {_size(e['disk_bytes'])} on disk and {where} has "
                         f"{_size(free)} free: shrink the splits, store fewer features (or store_signals = false), "
                         "or build elsewhere")
    available = _available_memory()
    if available is not None and e["memory_bytes"] > available:
        raise ValueError(f"{recipe.name}: one chunk of {recipe.chunk_size} windows in each of {workers} workers "
                         f"takes about {_size(e['memory_bytes'])} of memory and {_size(available)} is available: "
                         "lower chunk_size or --workers")
    minutes = 60 * e["cpu_hours"]
    wall = "on the cluster" if scheduler else f"about {minutes / workers:.2g} min on {workers} workers"
    return (f"{recipe.name}: {size}, roughly {minutes:.2g} CPU-min ({wall}, at the default task's simulation cost) "
            f"and {_size(e['disk_bytes'])} on disk")


def _stderr(line: str) -> None:
    print(f"gear-env: note: {line}", file=sys.stderr, flush=True)


def _size(n: float) -> str:
    return next(f"{n / 1024**k:.3g} {unit}" for k, unit in ((4, "TiB"), (3, "GiB"), (2, "MiB"), (1, "KiB"), (0, "B"))
                if n >= 1024**k or k == 0)


def _available_memory() -> int | None:
    """Bytes of memory available (Linux's MemAvailable), or None where it cannot be read."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def build_dataset(recipe_path: str | Path, out: str | Path, *, workers: int | None = None,
                  scheduler: str | None = None, overwrite: bool = False,
                  progress: Callable[[int, int], None] | None = None,
                  max_cpu_hours: float = MAX_CPU_HOURS, note: Callable[[str], None] | None = None) -> Store:
    """Build (or resume) the dataset of a recipe into ``out``.

    Args:
        recipe_path: the TOML recipe.
        out: the dataset folder (a Zarr v3 store).
        workers: local worker processes (default: all cores; 1 runs in this process).
        scheduler: address of a ``dask.distributed`` scheduler; the chunks then run on that cluster.
        overwrite: replace the dataset ``out`` holds (of another recipe, or damaged) once the new store is
            complete; until then it is left as it is (``Store.create_or_resume``). A folder of anything
            else is never replaced.
        progress: called with (samples done, samples total) after each chunk.
        max_cpu_hours: the build's CPU budget (``estimate_build``); past it the recipe is refused.
        note: called with each line worth telling the user: the estimate, once the workers are up, and
            what was done to finish a swap an earlier ``overwrite`` left half done (default: printed on
            stderr).

    One build at a time per folder: a second one is refused while the first holds the folder's lock.
    """
    recipe = load_recipe(recipe_path)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"--workers = {workers!r} must be an integer >= 1")
    if isinstance(max_cpu_hours, bool) or not isinstance(max_cpu_hours, int | float) or not max_cpu_hours > 0:
        raise ValueError(f"--max-cpu-hours = {max_cpu_hours!r} must be a number > 0")
    out = _out_path(out)
    note = note or _stderr
    estimate = _check_budget(recipe, out, workers, scheduler, max_cpu_hours)
    with build_lock(out), _stop_on_signals():
        recovered = recover_swap(out)
        if recovered:
            note(recovered)
        store = _build(recipe, out, workers, scheduler, overwrite, progress, lambda: note(estimate))
        if store.path != out:
            store = store.replace(out)
    return store


def _out_path(out: str | Path) -> Path:
    """``out`` made absolute (``--out .`` names the current folder); refused where it has no name (``/``)."""
    path = Path(out).absolute()
    path = Path(os.path.normpath(path))
    if not path.name:
        raise ValueError(f"--out = {out} has no folder name (the root of the file system): give a folder")
    return path


@contextlib.contextmanager
def _stop_on_signals():
    """SIGTERM raised as ``SystemExit`` for the ``with`` block (in the main thread), so that the build stops
    like on Ctrl-C: its workers terminated, its lock released, the chunks written kept."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _build(recipe, out: Path, workers, scheduler, overwrite: bool, progress, started: Callable[[], None]) -> Store:
    # The pool first: a scheduler that does not answer fails before the disk is touched.
    pool = _executor(workers, scheduler)
    started()
    if isinstance(pool, cf.ProcessPoolExecutor):  # its processes start at the first chunk
        compile_before_workers(lambda: _warm(recipe))
    try:
        store = _fill(pool, recipe, out, overwrite, progress)
    except BaseException:
        _stop(pool)  # a failure, Ctrl-C or SIGTERM: no worker left computing for nobody
        raise
    pool.shutdown()
    store.mark_complete()
    return store


def _fill(pool: cf.Executor, recipe, out: Path, overwrite: bool, progress) -> Store:
    """Create or resume the store and write every chunk not yet written, computed by ``pool``."""
    store = Store.create_or_resume(out, recipe, overwrite=overwrite)
    todo = [(split, c) for split in recipe.splits for c in range(recipe.chunks(split))
            if not store.has_chunk(split, c)]
    total = sum(s.size for s in recipe.splits.values())
    done = total - sum(store.chunk_length(split, c) for split, c in todo)
    if progress:
        progress(done, total)
    error = None
    futures = {pool.submit(compute_chunk, recipe.text, split, c): (split, c) for split, c in todo}
    for future in cf.as_completed(futures):
        if future.cancelled():
            continue
        if future.exception() is not None:
            # Stop what has not started, but keep every chunk that did finish: a rerun resumes there.
            error = error or future.exception()
            for pending in futures:
                pending.cancel()
            continue
        split, c = futures[future]
        try:
            store.write_chunk(split, c, future.result())
        except OSError as err:  # a full disk: Zarr's error may name no file
            if err.filename is None:
                raise OSError(err.errno, err.strerror or str(err), str(store.path)) from err
            raise
        done += store.chunk_length(split, c)
        if progress:
            progress(done, total)
    if error is not None:
        raise error
    return store


def _stop(pool: cf.Executor) -> None:
    """Cancel what has not started and terminate the worker processes (the executors have no public way to
    stop a running task: ``ProcessPoolExecutor._processes`` is where its processes are).

    A worker terminated while it sends its chunk leaves part of a message in the results' pipe; the pool's
    manager thread then waits for the rest, forever, since this process holds the pipe's writing end too, and
    the interpreter's exit waits for that thread (a build stopped by a signal hung so, now and then). Once the
    workers are gone that end is closed: the read ends, and the thread finds the pool broken and exits."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
    results = getattr(pool, "_result_queue", None)  # shutdown(wait=False) forgets it, without closing it
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=10)
    if results is not None and not any(process.is_alive() for process in processes):
        results._writer.close()


@contextlib.contextmanager
def build_lock(out: Path):
    """Hold ``out``'s build lock (a file beside it naming the holder) for the ``with`` block.

    A lock left by a build on this host whose process is gone (killed) is taken over.
    """
    lock = out.with_name(f".{out.name}.gear-env-lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "since": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                holder = json.loads(lock.read_text())
            except (OSError, ValueError):
                holder = {}
            if holder.get("host") == me["host"] and not _alive(holder.get("pid")):
                lock.unlink(missing_ok=True)  # its build was killed
                continue
            raise ValueError(
                f"--out = {out} is being built by another process (pid {holder.get('pid')} on "
                f"{holder.get('host')}, since {holder.get('since')}); wait for it, or remove {lock} if that "
                "build is gone") from None
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _alive(pid) -> bool:
    if not isinstance(pid, int):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


class _InProcess(cf.Executor):
    """The one-worker executor: runs each task when submitted, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as err:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(err)
        return future


def _executor(workers: int | None, scheduler: str | None) -> cf.Executor:
    if scheduler is not None:
        from distributed import Client

        try:
            client = Client(scheduler)
        except (ValueError, OSError) as err:  # a malformed address, or no scheduler answering there
            raise ValueError(f"scheduler = {scheduler!r} is not a reachable dask.distributed scheduler "
                             f"(e.g. tcp://10.0.0.5:8786): {err}") from None
        return _DaskExecutor(client)
    n = workers or os.cpu_count() or 1
    if n == 1:
        return _InProcess()
    # spawn: numba's threads and fork do not mix. Each worker loads the kernels from the disk cache, where
    # ``_build`` has them compiled first, and compiles any other it meets.
    return cf.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker)


def _warm(recipe: Recipe) -> None:
    """A short simulation per solver and motor model of the recipe's samplers: the kernels its chunks run."""
    samplers = {}
    for spec in recipe.splits.values():
        for sampler in (spec.sampler, spec.baseline_sampler):
            if sampler is not None:
                samplers.setdefault((sampler.solver, sampler.motor_model), sampler)
    rng = np.random.default_rng(0)
    simulate_batch([dataclasses.replace(s.sample(rng), duration_s=0.01) for s in samplers.values()])


class _DaskExecutor(cf.Executor):
    """``Client.get_executor`` with the client closed on exit."""

    def __init__(self, client):
        self.client = client
        self.executor = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self.executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.executor.shutdown(wait=wait)
        self.client.close()
