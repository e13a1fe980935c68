"""Numba's threading layer: TBB where it is installed, so that a forked process can run the kernels.

Numba tries TBB first, then OpenMP, then its workqueue. A pip-installed TBB puts libtbb in the environment's
``lib`` folder, off the loader's path, so numba cannot load it and takes GNU OpenMP, whose thread pool makes
any fork after the first parallel kernel abort the child ("fork() called from a process already using GNU
OpenMP"): multiprocessing's default start on Linux, and with it gymnasium's ``AsyncVectorEnv``. TBB is
fork-safe and thread-safe; loading libtbb by its path before the first kernel lets numba find it. A
``NUMBA_THREADING_LAYER`` the user set is left alone.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["preload_tbb"]


def preload_tbb() -> bool:
    """Load the environment's libtbb for numba (unless the user chose a layer); whether it was loaded."""
    if "NUMBA_THREADING_LAYER" in os.environ:
        return False
    path = os.path.join(sys.prefix, "lib", "libtbb.so.12")
    if not os.path.exists(path):
        return False
    ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    return True
