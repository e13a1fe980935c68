"""Building a dataset: chunks computed in parallel (locally or on Dask), written to a Zarr store.

Each chunk (``chunk_size`` consecutive samples of a split) is drawn from a
Generator seeded by the recipe seed, the split and the chunk index only, then
simulated as one batch and turned into features: the data are identical
whatever the number of workers, the scheduler or the order chunks finish in.
Workers compute; this process writes (so a remote cluster needs no shared
file system). A chunk counts as written only once its flag in the store is
set, after its arrays (Zarr writes each file atomically): an interrupted build
resumes with the chunks not flagged and rewrites any it had begun.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import datetime
import json
import multiprocessing
import os
import socket
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gear_env.data.recipe import load_recipe, parse_recipe
from gear_env.data.store import Store, tacho_capacity
from gear_env.detectability import detectability_dB
from gear_env.features import featurize
from gear_env.simulation import simulate_batch

__all__ = ["build_dataset", "compute_chunk"]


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


def build_dataset(recipe_path: str | Path, out: str | Path, *, workers: int | None = None,
                  scheduler: str | None = None, overwrite: bool = False,
                  progress: Callable[[int, int], None] | None = None) -> Store:
    """Build (or resume) the dataset of a recipe into ``out``.

    Args:
        recipe_path: the TOML recipe.
        out: the dataset folder (a Zarr v3 store).
        workers: local worker processes (default: all cores; 1 runs in this process).
        scheduler: address of a ``dask.distributed`` scheduler; the chunks then run on that cluster.
        overwrite: replace what ``out`` holds (a dataset of another recipe, other files) once the new
            store is complete; until then it is left as it is (``Store.create_or_resume``).
        progress: called with (samples done, samples total) after each chunk.

    One build at a time per folder: a second one is refused while the first holds the folder's lock.
    """
    recipe = load_recipe(recipe_path)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"--workers = {workers!r} must be an integer >= 1")
    out = Path(out)
    with build_lock(out):
        store = _build(recipe, out, workers, scheduler, overwrite, progress)
        if store.path != out:
            store = store.replace(out)
    return store


def _build(recipe, out: Path, workers, scheduler, overwrite: bool, progress) -> Store:
    # The pool first: a scheduler that does not answer fails before the disk is touched.
    with _executor(workers, scheduler) as pool:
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
            store.write_chunk(split, c, future.result())
            done += store.chunk_length(split, c)
            if progress:
                progress(done, total)
    if error is not None:
        raise error
    store.mark_complete()
    return store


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
    # spawn: numba's threads and fork do not mix; each worker compiles the kernels it meets, once, unless
    # the disk cache has them; the build says so once, here.
    from gear_env.physics.kernels import announce_compile_for_workers

    announce_compile_for_workers()
    return cf.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker)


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
