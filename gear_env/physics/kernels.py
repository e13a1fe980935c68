"""Compiled kernels on disk: which are cached, where, and the notice when compiling.

Only entry kernels, those called from Python and from no other kernel, are
cached (``entry_kernel``). A kernel compiled in this process that links a
callee loaded from numba's cache once gave other bits than a fresh compile
(the cached callee arrives as object code, so it is no longer optimized
together with its caller), which would make results depend on what the cache
held. An entry kernel is cached together with the callees compiled into it, so
the same machine code runs whether it was compiled here or loaded.

Every callee sets ``fastmath`` itself. Numba lets a callee that leaves it
unset inherit its first caller's, and keeps that compiled version for every
later caller of the same types: a callee shared by a ``fastmath`` kernel and
a plain one then gives bits that depend on which kernel the process compiled
first, and an entry kernel cached by such a process carries them to others
(a dataset once differed in 233 of 512 windows this way).
tests/test_kernels.py checks both rules on the package's source, and
tests/test_simulate.py checks the bits across processes with an empty, a
partly filled and a full cache.

The exact solver runs a batch one scenario per call of a one-scenario kernel
that releases the GIL, on a pool of ``numba.get_num_threads()`` Python threads
(``over_scenarios``), not in a ``numba.prange`` loop: the loop's parallel
wrapper cost 2.6-5.7 s of the first compile for each of its two kernels (the
contact law's and the linear mesh's), and the bits are the same (each
scenario runs serially on one thread either way). Its steady search, Python
around the kernels, runs on the same pool, and so do the kernels a first
simulation and observation compile besides (the drive's edges, the motor's
slip, the transmission error, the anti-alias filter, the SWVD's lag
products: ``over_pieces``), whose parallel wrappers had cost 0.2-1.0 s of
compiling each.

The cache lives under ``kernel_dir() / <hash of the package's source>``:
numba keys a cached kernel on its own file's time stamp only, so an edit to a
callee in another file would otherwise load a stale kernel. Numba caches only
functions defined in a file, so the exact solver's generated kernels are
written there as modules named by the hash of their source.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numba
from numba.core import config, event

__all__ = ["compile_before_workers", "entry_kernel", "generated_module", "kernel_dir", "over_pieces",
           "over_scenarios", "quiet_worker"]


def kernel_dir() -> Path:
    """The package's kernel cache: under ``NUMBA_CACHE_DIR`` when set, else the user's cache folder, then a
    folder per version of the package's source."""
    root = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "gear_env-kernels" / _source_hash()


@functools.cache
def _source_hash() -> str:
    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def entry_kernel(**options):
    """``numba.njit(**options)``, cached on disk under ``kernel_dir()``: for kernels no other kernel calls."""

    def decorate(fn):
        with _cache_dir():
            try:
                return numba.njit(cache=True, **options)(fn)
            except RuntimeError:  # numba found no writable cache folder at all: compile in every process
                return numba.njit(**options)(fn)

    return decorate


@contextlib.contextmanager
def _cache_dir():
    # Numba picks a function's cache folder when it is decorated, from config.CACHE_DIR: set it for
    # gear_env's kernels only, and put back what the user's own numba code uses.
    old = config.CACHE_DIR
    config.CACHE_DIR = str(kernel_dir())
    try:
        yield
    finally:
        config.CACHE_DIR = old


def generated_module(name: str, source: str) -> tuple[ModuleType, bool]:
    """The module of generated ``source`` and whether numba can cache its functions (with ``entry_kernel``).

    It is imported from ``kernel_dir() / f"{name}_{hash}.py"``; when that
    folder cannot be written the module is built in memory and its kernels
    are compiled in every process.
    """
    stem = f"{name}_{hashlib.sha256(source.encode()).hexdigest()[:16]}"
    path = kernel_dir() / f"{stem}.py"
    try:
        if not path.is_file() or path.read_text() != source:
            path.parent.mkdir(parents=True, exist_ok=True)
            # Beside the target and renamed into place: processes compiling at once never read half a file.
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(source)
            os.replace(tmp, path)
    except OSError:
        module = ModuleType(stem)
        exec(compile(source, f"<gear_env generated {stem}>", "exec"), module.__dict__)  # noqa: S102 - our own source
        return module, False
    spec = importlib.util.spec_from_file_location(f"gear_env._generated.{stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[spec.name] = module
    return module, True


NOTICE = ("gear-env: compiling the numerical kernels (15-25 s of CPU, once per version of the package: later "
          "processes load them from numba's disk cache)")


class _CompileNotice(event.Listener):
    """Says once per process, on stderr, that a cached gear_env kernel is being compiled (a cache miss), and
    counts them (``compiled``)."""

    def __init__(self):
        self.said = False
        self.compiled = 0

    def on_start(self, ev):
        dispatcher = ev.data["dispatcher"]
        module = getattr(dispatcher.py_func, "__module__", "") or ""
        if not module.startswith("gear_env") or dispatcher.stats.cache_path is None:
            return
        self.compiled += 1
        if not self.said:
            self.said = True
            print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev):
        pass


_NOTICE = _CompileNotice()
event.register("numba:compile", _NOTICE)


def compile_before_workers(warm: Callable[[], None]) -> None:
    """Before starting worker processes: run ``warm`` here. It loads the kernels it runs from the disk cache,
    or where they are not there yet (a first-ever run) compiles and caches them, once, for the workers, which
    would each compile them otherwise. Compiling is said on stderr (``NOTICE``, once per process) and when
    done; the workers stay quiet (``quiet_worker``)."""
    compiled, start = _NOTICE.compiled, time.process_time()
    warm()
    if _NOTICE.compiled > compiled:
        print(f"gear-env: kernels compiled in {time.process_time() - start:.0f} s of CPU; the workers load them "
              "from the disk cache", file=sys.stderr, flush=True)


def quiet_worker() -> None:
    """In a worker process: its compiling was announced by the process that started it."""
    _NOTICE.said = True


def over_scenarios(work: Callable, count: int, arguments: Callable[[int], tuple]) -> list:
    """``[work(*arguments(b)) for b in range(count)]``, on ``numba.get_num_threads()`` threads (one in a
    dataset's worker process, which sets it). ``work`` releases the GIL where it spends its time (a kernel
    compiled with ``nogil=True``, or Python around such kernels and numpy's linear algebra). Each scenario
    runs on one thread, so the results do not depend on the thread count. Called from one of the pool's own
    threads it runs serially (the pool's threads waiting on the pool would deadlock)."""
    threads = min(numba.get_num_threads(), count)
    if threads <= 1 or threading.current_thread().name.startswith(_POOL_NAME):
        return [work(*arguments(b)) for b in range(count)]
    pool = _pool(threads)
    futures = [pool.submit(work, *arguments(b)) for b in range(count)]
    try:
        return [f.result() for f in futures]
    except BaseException:  # an error or Ctrl-C: the scenarios not yet started are dropped, not run for nobody
        for f in futures:
            f.cancel()
        raise


def over_pieces(work: Callable, rows: int, length: int, arguments: Callable[[int, int, int], tuple]) -> None:
    """``work(*arguments(row, start, stop))`` over pieces that cover rows x range(length) (``over_scenarios``):
    one piece per row, or where there are fewer rows than threads each row in as many pieces as threads. For
    kernels whose every element is computed alone, so that no cut changes a bit."""
    cuts = 1 if rows >= numba.get_num_threads() else numba.get_num_threads()
    pieces = [(r, length * i // cuts, length * (i + 1) // cuts) for r in range(rows) for i in range(cuts)]
    over_scenarios(work, len(pieces), lambda j: arguments(*pieces[j]))


_POOL_NAME = "gear_env-kernel"


@functools.cache
def _pool(threads: int) -> concurrent.futures.ThreadPoolExecutor:
    return concurrent.futures.ThreadPoolExecutor(threads, thread_name_prefix=_POOL_NAME)


os.register_at_fork(after_in_child=_pool.cache_clear)  # a forked child has none of its parent's threads
