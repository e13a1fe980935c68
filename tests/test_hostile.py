"""Hostile files at every command and loader that reads one: each is refused with one line that names it, in
seconds (no traceback, no hang, nothing accepted silently); the dataset store serves only what it stored."""

import contextlib
import gzip
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import zarr

from gear_env.cli import main
from gear_env.data import GearDataset, Store, build_dataset, open_split
from gear_env.data.store import staging_path, swap_paths
from gear_env.records import MAX_RECORD_BYTES

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "datasets" / "quick.toml"
LIMIT_S = 60  # far above any refusal (well under a second each): a hang fails the test, not CI


class Hang(BaseException):
    """A block that ran past its deadline: a BaseException, so that no ``except OSError`` of the code under
    test can turn the hang into a clean-looking error (TimeoutError is an OSError)."""


@contextlib.contextmanager
def deadline(seconds: int = LIMIT_S):
    """Fail, rather than hang, when the block takes longer than ``seconds``."""
    def expired(signum, frame):
        raise Hang(f"no answer within {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _bomb_gzip(path: Path) -> None:
    """Past MAX_RECORD_BYTES of text once expanded, from about a MiB on disk: gzip members one after another."""
    member = gzip.compress(b"0.0\n" * (1 << 18), compresslevel=9)  # 1 MiB of text each
    with open(path, "wb") as f:
        for _ in range((MAX_RECORD_BYTES >> 20) + 2):
            f.write(member)


def _bomb_npz(path: Path) -> None:
    block = np.zeros(1 << 17).tobytes()  # 1 MiB of zeros, which deflate packs to a kilobyte
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z, z.open("x.npy", "w", force_zip64=True) as f:
        for _ in range((MAX_RECORD_BYTES >> 20) + 2):
            f.write(block)


def _make(kind: str, path: Path) -> Path:
    """A hostile file of ``kind`` at ``path`` (its suffix kept)."""
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "binary":
        path.write_bytes(np.random.default_rng(0).bytes(3000))
    elif kind == "not UTF-8":
        path.write_bytes("name = \"caf\xe9\"\n".encode("latin-1"))
    elif kind == "deep JSON":
        path.write_text("[" * 200_000 + "]" * 200_000)
    elif kind == "FIFO":
        os.mkfifo(path)
    elif kind == "endless device":
        path.symlink_to("/dev/zero")
    elif kind == "folder":
        path.mkdir()
    elif kind == "zip bomb":
        (_bomb_npz if path.suffix == ".npz" else _bomb_gzip)(path)
    else:
        raise AssertionError(kind)
    return path


KINDS = ("empty", "binary", "not UTF-8", "deep JSON", "FIFO", "endless device", "folder")


@pytest.fixture(scope="module")
def signal_csv(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("signal") / "record.csv"
    np.savetxt(path, np.random.default_rng(0).standard_normal(20000), delimiter=",")
    return path


def _model_folder(root: Path) -> Path:
    model = root / "model"
    model.mkdir()
    np.savez(model / "weights.npz", x=np.zeros(2))
    return model


def _dataset_folder(root: Path) -> Path:
    folder = root / "dataset"
    folder.mkdir()
    return folder


# (entry, suffix of the hostile file, the file it is, argv around it)
DIAGNOSE = ["--fs", "20000", "--teeth", "20,40", "--model", "MODEL"]
ENTRIES = {
    "simulate SCENARIO": ("scenario.json", lambda f, o: ["simulate", f, "--out", o / "out.npz"]),
    "sample --sampler": ("sampler.json", lambda f, o: ["sample", "--n", "1", "--seed", "0", "--sampler", f,
                                                       "--out", o / "s"]),
    "dataset build RECIPE": ("recipe.toml", lambda f, o: ["dataset", "build", f, "--out", o / "d"]),
    "benchmark-baseline --recipe": ("recipe.toml", lambda f, o: ["benchmark-baseline", "--recipe", f, "--out",
                                                                 o / "b"]),
    **{f"diagnose SIGNAL ({suffix})": (f"record{suffix}", lambda f, o: ["diagnose", f, *DIAGNOSE])
       for suffix in (".csv", ".csv.gz", ".npy", ".npz", ".wav", ".mat")},
    "diagnose --baseline": ("healthy.csv", lambda f, o: ["diagnose", "SIGNAL", *DIAGNOSE, "--baseline", f]),
    "diagnose --shaft-speed": ("tacho.csv", lambda f, o: ["diagnose", "SIGNAL", *DIAGNOSE, "--shaft-speed", f]),
    "diagnose --model config.json": ("model/config.json", lambda f, o: ["diagnose", "SIGNAL", *DIAGNOSE]),
    "dataset info zarr.json": ("dataset/zarr.json", lambda f, o: ["dataset", "info", f.parent, "--verify"]),
    "dataset check zarr.json": ("dataset/zarr.json", lambda f, o: ["dataset", "check", f.parent]),
    "dataset export zarr.json": ("dataset/zarr.json", lambda f, o: ["dataset", "export", f.parent, "--out",
                                                                    o / "pq"]),
}
CASES = [(entry, kind) for entry in ENTRIES for kind in KINDS]
CASES += [(entry, "zip bomb") for entry in ("diagnose SIGNAL (.csv.gz)", "diagnose SIGNAL (.npz)")]


@pytest.mark.parametrize(("entry", "kind"), CASES)
def test_a_hostile_file_is_refused_in_one_line_naming_it(entry, kind, tmp_path, signal_csv, capsys):
    name, argv = ENTRIES[entry]
    model = _model_folder(tmp_path)
    if name.startswith("dataset/"):
        _dataset_folder(tmp_path)
    hostile = _make(kind, tmp_path / name)
    args = [str(a) for a in argv(hostile, tmp_path)]
    args = [str(signal_csv) if a == "SIGNAL" else str(model) if a == "MODEL" else a for a in args]
    with deadline():
        code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("gear-env: error:")]
    assert code == 2 and len(errors) == 1, (code, err)
    # A dataset is named by its folder (the metadata file's path begins with it), any other file by its path.
    named = hostile.parent if entry.startswith("dataset") and name.startswith("dataset/") else hostile
    assert str(named) in errors[0], errors[0]
    assert not any(tmp_path.glob("out.npz")) and not (tmp_path / "d").exists() and not (tmp_path / "pq").exists()


def test_every_refusal_of_the_survey_is_quick(tmp_path, signal_csv, capsys):
    """The bombs are refused before they are expanded: in well under a second, not after 512 MiB of text."""
    for suffix in (".csv.gz", ".npz"):
        bomb = _make("zip bomb", tmp_path / f"bomb{suffix}")
        assert bomb.stat().st_size < 8 << 20  # megabytes on disk
        start = time.perf_counter()
        assert main(["diagnose", str(bomb), *DIAGNOSE[:-1], str(tmp_path)]) == 2
        assert time.perf_counter() - start < LIMIT_S
        assert f"the record holds more than {MAX_RECORD_BYTES >> 20} MiB decompressed" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["symlink", "device", "FIFO", "folder"])
def test_simulate_out_refuses_what_is_not_a_regular_file(kind, tmp_path, capsys, monkeypatch):
    """``simulate --out`` writes only a regular file: a symbolic link (to a file or not), a device node, a FIFO
    or a folder is refused before simulating, and left as it was."""
    import gear_env.simulation

    scenario = tmp_path / "s.json"
    scenario.write_text('{"duration_s": 0.01}')
    out = tmp_path / "out.npz"
    if kind == "symlink":
        (tmp_path / "target.npz").write_text("mine")
        out.symlink_to(tmp_path / "target.npz")
    elif kind == "device":
        out = Path("/dev/null")
    elif kind == "FIFO":
        os.mkfifo(out)
    else:
        out.mkdir()
    monkeypatch.setattr(gear_env.simulation, "simulate", lambda *a: pytest.fail("simulated"))
    with deadline():
        assert main(["simulate", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    what = {"symlink": "is a symbolic link", "device": "is a character device", "FIFO": "is a FIFO (named pipe)",
            "folder": "is a folder"}[kind]
    assert f"gear-env: error: --out = {out} {what}" in err
    if kind == "symlink":
        assert out.is_symlink() and (tmp_path / "target.npz").read_text() == "mine"


# -- the store ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("store") / "quick"
    build_dataset(QUICK, out, workers=1)
    return out


def _copy(built: Path, tmp_path: Path, name: str = "copy") -> Path:
    copy = tmp_path / name
    shutil.copytree(built, copy, symlinks=True)
    return copy


def _refused_everywhere(path: Path, match: str, capsys) -> None:
    """``dataset info --verify`` names the problem (exit 1) and every reader refuses the split."""
    assert main(["dataset", "info", str(path), "--verify"]) == 1
    assert match in capsys.readouterr().err
    with pytest.raises(ValueError, match="the dataset is damaged"):
        open_split(path, "train")
    with pytest.raises(ValueError, match="the dataset is damaged"):
        GearDataset(path, "train", feature="spectrum")
    import gymnasium as gym

    with pytest.raises(ValueError, match="the dataset is damaged"):
        gym.make("gear_env:GearDiagnosis-v0", observation="spectrum", dataset=str(path), split="train")


def test_edited_axes_and_manifest_are_refused_by_every_reader(built, tmp_path, capsys):
    """The axes arrays and the manifest are covered by the store's checksums: an edited axis value, an edited
    manifest field, a deleted axes array and deleted root checksums are each named and refused."""
    axis = _copy(built, tmp_path, "axis")
    root = zarr.open_group(str(axis), mode="r+")
    freq = root["axes/spectrum/frequency_Hz"]
    freq[0] = 123.0
    _refused_everywhere(axis, "axes/spectrum/frequency_Hz is damaged (its checksum differs)", capsys)

    manifest = _copy(built, tmp_path, "manifest")
    root = zarr.open_group(str(manifest), mode="r+")
    m = dict(root.attrs["manifest"])
    m["sample_rate_Hz"] = 40000.0
    root.attrs["manifest"] = m
    _refused_everywhere(manifest, "the manifest is edited or damaged (its checksum differs)", capsys)

    gone = _copy(built, tmp_path, "gone")
    shutil.rmtree(gone / "axes" / "envelope")
    _refused_everywhere(gone, "axes/envelope/frequency_Hz is missing", capsys)

    unsummed = _copy(built, tmp_path, "unsummed")
    root = zarr.open_group(str(unsummed), mode="r+")
    del root.attrs["checksums"]
    _refused_everywhere(unsummed, "no checksums of its manifest and axes", capsys)


def test_a_split_is_verified_again_once_its_files_change(built, tmp_path):
    """A process that opened a split re-verifies it when a file under it changed since (size or mtime): an edit
    made after the first open is refused at the next."""
    copy = _copy(built, tmp_path)
    assert len(open_split(copy, "train")) == 48
    chunk = next(p for p in sorted((copy / "train" / "features" / "spectrum" / "c").rglob("*")) if p.is_file())
    raw = bytearray(chunk.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    chunk.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="train chunk 0: features/spectrum"):
        open_split(copy, "train")
    with pytest.raises(ValueError, match="train chunk 0: features/spectrum"):
        GearDataset(copy, "train", feature="spectrum")


@pytest.mark.parametrize("kind", ["FIFO", "endless device"])
def test_a_store_holding_a_file_that_is_not_regular_is_refused(kind, built, tmp_path, capsys):
    """A chunk file replaced by a FIFO (a read would block forever) or a link to /dev/zero (it would never
    end): named at once by info, verify and the readers."""
    copy = _copy(built, tmp_path)
    chunk = next(p for p in sorted((copy / "train" / "labels" / "faulty" / "c").rglob("*")) if p.is_file())
    chunk.unlink()
    _make(kind, chunk)
    with deadline():
        for argv in (["dataset", "info", str(copy)], ["dataset", "info", str(copy), "--verify"]):
            assert main(argv) == 2
            assert f"gear-env: error: {chunk} is not a regular file (in the dataset {copy})" in capsys.readouterr().err
        with pytest.raises(ValueError, match="is not a regular file"):
            open_split(copy, "train")


def test_info_on_a_damaged_label_chunk_names_it_and_verify_lists_the_damage(built, tmp_path, capsys):
    copy = _copy(built, tmp_path)
    chunk = next(p for p in sorted((copy / "train" / "labels" / "severity" / "c").rglob("*")) if p.is_file())
    chunk.write_bytes(b"\x28\xb5\x2f\xfd garbage")  # a zstd frame header and nothing sensible
    assert main(["dataset", "info", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "train/labels/severity cannot be read" in err and "--verify lists every problem" in err
    assert main(["dataset", "info", str(copy), "--verify"]) == 1
    assert "train chunk 0: labels/severity" in capsys.readouterr().err


# -- swaps, targets, budgets ------------------------------------------------------------------------------


def test_an_interrupted_overwrite_swap_is_finished_by_the_next_build(built, tmp_path, capsys):
    """Killed between the swap's renames, the target is gone: ``dataset info`` says where its content is,
    and the next build moves the complete new store in (saying so). Killed after them, the old copy is
    removed. With no complete new store, the old content is put back."""
    target = tmp_path / "data"
    staged, old = swap_paths(target)
    _copy(built, tmp_path, staged.name)
    (tmp_path / old.name).mkdir()
    (old / "zarr.json").write_text("{}")
    assert main(["dataset", "info", str(target)]) == 2
    assert f"an interrupted --overwrite left its old content in {old}" in capsys.readouterr().err
    assert main(["dataset", "build", str(QUICK), "--out", str(target), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert f"gear-env: note: finished an interrupted --overwrite: the complete new dataset moved from {staged}" in err
    assert Store.open(target).complete and not staged.exists() and not old.exists()

    old.mkdir()
    assert main(["dataset", "build", str(QUICK), "--out", str(target), "--workers", "1"]) == 0
    assert f"removed {old}, the old content of {target}" in capsys.readouterr().err and not old.exists()

    target.rename(old)  # killed after the first rename, with no staged store left
    assert main(["dataset", "build", str(QUICK), "--out", str(target), "--workers", "1"]) == 0
    assert "without a complete new store: put it back" in capsys.readouterr().err
    assert Store.open(target).complete and not old.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]


def test_out_dot_and_root_are_named(tmp_path, capsys, monkeypatch):
    (tmp_path / "notes.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    assert main(["dataset", "build", str(QUICK), "--out", "."]) == 2
    assert f"--out = {tmp_path} holds files that are not a gear-env dataset" in capsys.readouterr().err
    assert main(["dataset", "build", str(QUICK), "--out", "/"]) == 2
    assert "--out = / has no folder name" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_builds_past_their_budgets_are_refused_before_anything_is_written(tmp_path, capsys, monkeypatch):
    """Estimated CPU-hours past --max-cpu-hours, bytes past the disk's free space and one chunk's memory past
    what is available are refused with the estimate, and nothing is written (no folder, no lock)."""
    import gear_env.data.build as build

    huge = tmp_path / "huge.toml"
    huge.write_text(QUICK.read_text().replace("size = 48", "size = 1000000000000"))
    out = tmp_path / "out"
    assert main(["dataset", "build", str(huge), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    # The figure holds the features as timed on this machine: only its form is fixed.
    assert re.search(r"quick: 1e\+12 windows would take about [0-9.]+e\+0[6-9] CPU-hours, past the budget of 1000",
                     err), err
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--max-cpu-hours", "1e-4"]) == 2
    assert "past the budget of 0.0001" in capsys.readouterr().err
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--max-cpu-hours", "0"]) == 2
    assert "--max-cpu-hours = 0.0 must be a number > 0" in capsys.readouterr().err
    monkeypatch.setattr(build.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(1 << 40, 1 << 40, 1 << 20))
    assert main(["dataset", "build", str(QUICK), "--out", str(out)]) == 2
    assert f"quick: 80 windows take about 12.8 MiB on disk and {tmp_path} has 1 MiB free" in capsys.readouterr().err
    monkeypatch.undo()
    monkeypatch.setattr(build, "_available_memory", lambda: 1 << 20)
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--workers", "2"]) == 2
    assert "one chunk of 8 windows in each of 2 workers takes about" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["huge.toml"]


def test_a_full_disk_names_the_dataset(tmp_path, capsys, monkeypatch):
    def full(self, split, chunk, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Store, "write_chunk", full)
    out = tmp_path / "out"
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--workers", "1"]) == 2
    assert f"gear-env: error: {out}: No space left on device" in capsys.readouterr().err


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(stat.parent.name))
    return kids


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie (its parent gone, not yet reaped) runs nothing


def test_a_result_torn_by_a_stopped_worker_does_not_hang_the_pool():
    """A worker terminated while it sends its chunk leaves part of a message in the pool's results pipe: the
    manager thread waited for the rest forever, and the interpreter's exit for it (a stopped build hung now and
    then). Here the torn message is written by hand; the build's ``_stop`` must end the thread."""
    import concurrent.futures as cf
    import multiprocessing
    import struct

    from gear_env.data.build import _stop

    pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
    assert pool.submit(abs, -1).result() == 1  # the worker and the manager thread are up
    manager, writer = pool._executor_manager_thread, pool._result_queue._writer
    os.write(writer.fileno(), struct.pack("!i", 1000) + b"torn")  # a header for 1,000 bytes, 4 of them sent
    time.sleep(0.5)  # the manager thread is reading the rest now
    _stop(pool)
    manager.join(timeout=10)
    if manager.is_alive():  # do not leave this test's process hanging at exit
        writer.close()
    assert not manager.is_alive()


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 128 + signal.SIGTERM), (signal.SIGINT, 130)])
def test_a_signal_stops_the_build_and_all_its_workers(signum, code, tmp_path):
    """SIGTERM or SIGINT to a build with worker processes: it exits within seconds, its workers with it, its
    lock released; the chunks it wrote are kept and the rerun resumes from them."""
    out = tmp_path / "stopped"
    # Ctrl-C's handler set in the child: a shell without job control starts background commands with SIGINT
    # ignored, and Python keeps an ignored SIGINT ignored, so under such a runner the build would never see it.
    sigint = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
              "runpy.run_module('gear_env.cli', run_name='__main__')")
    cmd = [sys.executable, "-c", sigint, "dataset", "build", str(QUICK), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline_s = time.monotonic() + 120
        while len(workers := [k for k in _children(proc.pid) if _running(k)]) < 2:
            assert proc.poll() is None and time.monotonic() < deadline_s, "no workers started"
            time.sleep(0.2)
        # The first of its 10 chunks written: the workers are computing and most of the build is still to come
        # (a fixed wait let a fast machine finish the whole build before the signal).
        while not any(out.glob("*/written/c/*")):
            assert proc.poll() is None and time.monotonic() < deadline_s, "no chunk written"
            time.sleep(0.05)
        proc.send_signal(signum)
        assert proc.wait(timeout=30) == code
    finally:
        proc.kill()
    assert "Traceback" not in proc.stderr.read()
    time.sleep(1)
    assert not [w for w in workers if _running(w)]
    assert not out.with_name(f".{out.name}.gear-env-lock").exists()
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--workers", "1"]) == 0
    assert Store.open(out).complete and not staging_path(out).exists()


def test_json_nesting_and_non_utf8_recipes_are_named_by_the_python_loaders(tmp_path):
    from gear_env import Scenario
    from gear_env.data import RecipeError, load_recipe
    from gear_env.learn.saved import load_record

    with pytest.raises(ValueError, match="scenario JSON is JSON nested too deeply to parse"):
        Scenario.from_json("[" * 200_000 + "]" * 200_000)
    recipe = _make("not UTF-8", tmp_path / "r.toml")
    with pytest.raises(RecipeError, match=rf"recipe = {recipe}: not UTF-8 text \(byte 11: invalid continuation byte\)"):
        load_recipe(recipe)
    model = _model_folder(tmp_path)
    (model / "config.json").write_text('{"config": ' + "[" * 200_000 + "]" * 200_000 + "}")
    with pytest.raises(ValueError, match=r"config.json \(the record save_model writes\) is JSON nested too deeply"):
        load_record(model)
