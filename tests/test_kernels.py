"""The rules that keep numba's disk cache and compile order from changing results (see gear_env.physics.kernels)."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gear_env
from gear_env.physics.exact import _kernel_source

PACKAGE = Path(gear_env.__file__).parent


def _kernels(tree: ast.AST) -> dict[str, bool]:
    """Each compiled function's name -> whether it is cached (``entry_kernel``, or numba's own ``cache``)."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for d in node.decorator_list:
                call = d if isinstance(d, ast.Call) else None
                target = ast.unparse(call.func if call else d)
                if target in ("numba.njit", "njit", "numba.jit", "entry_kernel"):
                    out[node.name] = target == "entry_kernel" or any(
                        k.arg == "cache" for k in (call.keywords if call else []))
    return out


def _calls(tree: ast.AST) -> dict[str, set[str]]:
    """Each function's name -> the names it calls."""
    return {node.name: {ast.unparse(c.func).split(".")[-1] for c in ast.walk(node) if isinstance(c, ast.Call)}
            for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}


def test_no_kernel_calls_a_cached_kernel():
    trees = [ast.parse(p.read_text()) for p in PACKAGE.rglob("*.py")]
    generated = ast.parse(_kernel_source(3))
    kernels, calls = {}, {}
    for tree in trees:
        kernels |= _kernels(tree)
        calls |= _calls(tree)
    cached = {name for name, c in kernels.items() if c}
    assert {"newmark_batch", "drive_batch", "_contact_scenario", "contact_batch", "_lag_products",
            "_resonance_bank"} <= cached  # the rule is applied
    for name, callees in (calls | _calls(generated)).items():
        if name in kernels or name == "propagate":
            assert not callees & (cached - {name}), f"kernel {name} calls the cached kernels {callees & cached}"


def test_every_callee_sets_its_own_fastmath():
    """A callee without ``fastmath`` inherits its first caller's (numba's ``inherit_if_not_set``)."""
    unset = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                for d in node.decorator_list:
                    target = ast.unparse(d.func if isinstance(d, ast.Call) else d)
                    keywords = {k.arg for k in d.keywords} if isinstance(d, ast.Call) else set()
                    if target in ("numba.njit", "njit", "numba.jit") and "fastmath" not in keywords:
                        unset.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}")
    assert not unset, f"numba callees without their own fastmath: {unset}"


ORDER = """
import sys, numba, numpy as np
from gear_env.physics import exact
rng = np.random.default_rng(0)
lam = rng.normal(size=(2, 3, 16)) * 3e3 + 1j * rng.normal(size=(2, 3, 16)) * 5e4
lam[0, 0, :4] *= 1e-6  # the series branch too
forcing, te = (rng.normal(size=lam.shape) + 1j * rng.normal(size=lam.shape) for _ in range(2))
if sys.argv[1] == "fastmath-first":  # a fastmath kernel compiles the shared callee first
    numba.njit(fastmath={"contract"})(lambda x: exact._phi012(x)[1])(1e-2 + 1j)
out = np.zeros((2, 3, 10, 16))
exact._regular_table(lam, forcing, te, 1.25e-5, out)
np.save(sys.argv[2], out)
"""


def test_a_shared_callee_gives_the_same_bits_whichever_kernel_compiles_it_first(tmp_path):
    """The regression: ``exact._phi012``, called by the plain ``_regular_table`` and the fastmath exact step,
    gave ``_regular_table`` other bits (6.8e-21 apart) when a fastmath kernel had compiled it first."""
    outs = []
    for mode in ("plain", "fastmath-first"):
        env = {"NUMBA_CACHE_DIR": str(tmp_path / mode), "PATH": "/usr/bin:/bin"}
        subprocess.run([sys.executable, "-c", ORDER, mode, str(tmp_path / f"{mode}.npy")], check=True, env=env,
                       capture_output=True)
        outs.append(np.load(tmp_path / f"{mode}.npy"))
    assert np.array_equal(outs[0], outs[1])


TINY_BUILD = """name = "tiny"
seed = 1
chunk_size = 2
[sampler]
duration_s = 0.05
[sampler.solver]
method = "exact"
warmup_s = 0.05
[splits.train]
size = 4
[features.spectrum]
kind = "spectrum"
segment_length = 256
"""


def test_a_first_ever_build_compiles_once_for_its_workers(tmp_path):
    """With this version's cache empty, a build on two workers compiles the simulation's kernels in the parent,
    saying so once before and once when done; the workers load them (numba's cache log: each kernel saved
    once, by one process, and loaded by the workers). With the cache filled, nothing is said."""
    from gear_env.physics import kernels

    (tmp_path / "tiny.toml").write_text(TINY_BUILD)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "NUMBA_DEBUG_CACHE": "1", "PATH": "/usr/bin:/bin"}
    cli = [sys.executable, "-m", "gear_env.cli", "dataset", "build", str(tmp_path / "tiny.toml"), "--workers", "2"]
    first = subprocess.run([*cli, "--out", str(tmp_path / "a")], env=env, capture_output=True, text=True, check=True)
    assert first.stderr.count(kernels.NOTICE) == 1 and first.stderr.count("gear-env: kernels compiled in") == 1
    log = first.stdout + first.stderr
    saved = [line for line in log.splitlines() if "data saved to" in line and "_contact_scenario" in line]
    loaded = [line for line in log.splitlines() if "data loaded from" in line and "_contact_scenario" in line]
    assert len(saved) == 1 and len(loaded) >= 1  # compiled once, in the parent; loaded by the workers
    again = subprocess.run([*cli, "--out", str(tmp_path / "b")], env=env, capture_output=True, text=True, check=True)
    assert kernels.NOTICE not in again.stderr and "kernels compiled" not in again.stderr
    assert not [line for line in again.stdout.splitlines() if "data saved to" in line]


def test_over_scenarios_keeps_the_order_and_raises_a_scenarios_error():
    import numba

    from gear_env.physics.kernels import over_scenarios

    threads = numba.get_num_threads()
    try:
        for n in (1, 2):
            numba.set_num_threads(n)
            assert over_scenarios(lambda a, b: a * b, 5, lambda b: (b, 10)) == [0, 10, 20, 30, 40]
            with pytest.raises(ZeroDivisionError):
                over_scenarios(lambda b: 1 // b, 3, lambda b: (b - 1,))
            nested = over_scenarios(lambda b: over_scenarios(lambda c: b + c, 2, lambda c: (c,)), 3, lambda b: (b,))
            assert nested == [[0, 1], [1, 2], [2, 3]]  # a call from the pool's threads runs there, serially
    finally:
        numba.set_num_threads(threads)
