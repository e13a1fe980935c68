"""Recipes, the Zarr store, the parallel/distributed builder, resume after SIGKILL, and the readers."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from gear_env.cli import main
from gear_env.data import (
    FAULT_CLASSES,
    LABEL_FIELDS,
    GearDataset,
    RecipeError,
    Store,
    build_dataset,
    load_recipe,
    open_split,
    summary,
)
from gear_env.data.read import DatasetSplit
from gear_env.detectability import detectability_dB

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "datasets" / "quick.toml"
ARRAYS = ("features/spectrum", "features/envelope", "features/stft", "features/swvd", "features/order", "signals",
          "scenario", "labels/faulty", "labels/fault_type", "labels/severity", "labels/load_frequency_Hz")


def assert_same_data(a: Path, b: Path) -> None:
    ga, gb = zarr.open_group(str(a), mode="r"), zarr.open_group(str(b), mode="r")
    for split in load_recipe(QUICK).splits:
        for name in ARRAYS:
            x, y = ga[f"{split}/{name}"][:], gb[f"{split}/{name}"][:]
            if x.dtype.kind == "f":
                assert np.array_equal(x, y, equal_nan=True), (split, name)
            else:
                assert np.array_equal(x, y), (split, name)


@pytest.fixture(scope="module")
def quick_one_worker(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "quick-1"
    store = build_dataset(QUICK, out, workers=1)
    assert store.complete
    return out


def test_workers_and_dask_give_identical_datasets(quick_one_worker, tmp_path):
    two = tmp_path / "quick-2"
    build_dataset(QUICK, two, workers=2)
    assert_same_data(quick_one_worker, two)
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        dask = tmp_path / "quick-dask"
        build_dataset(QUICK, dask, scheduler=cluster.scheduler_address)
    assert_same_data(quick_one_worker, dask)


def test_store_layout_manifest_and_chunking(quick_one_worker):
    store = Store.open(quick_one_worker)
    m = store.manifest
    recipe = load_recipe(QUICK)
    assert m["recipe_sha256"] == recipe.sha256 and m["recipe_text"] == QUICK.read_text() and m["complete"]
    assert m["splits"] == {"train": 48, "validation": 16, "test": 16} and m["seed"] == 0
    assert set(m["features"]) == {"spectrum", "envelope", "stft", "swvd", "order", "order_swvd", "envelope_order",
                                  "indicators"}
    assert list(store.root["axes/indicators/indicator"][:])[:3] == ["rms", "kurtosis", "crest_factor"]
    swvd = store.root["train/features/swvd"]
    assert swvd.dtype == np.float32 and swvd.chunks[0] == recipe.chunk_size and swvd.shape[0] == 48
    assert tuple(m["features"]["swvd"]["shape"]) == swvd.shape[1:]
    # The stored scenario regenerates the stored signal.
    split = open_split(quick_one_worker, "test")
    from gear_env import simulate

    sc = split.scenario(3)
    np.testing.assert_allclose(split.signals[3], simulate(sc).acceleration.astype(np.float32), rtol=0, atol=0)
    assert split.labels()["fault_type"][3] == sc.labels["fault_type"]
    # Every label field is stored; the detectability is NaN exactly where the window is healthy, and a faulty
    # window's is its paired simulation's, recomputed here from the stored scenario.
    labels = open_split(quick_one_worker, "train").labels()
    assert set(labels) == set(LABEL_FIELDS) == set(sc.labels) | {"detectability_dB", "machine", "baseline"}
    assert (labels["machine"] == -1).all() and not labels["baseline"].any()  # no machines in this recipe
    faulty = labels["faulty"] | labels["worn"]
    assert np.all(np.isnan(labels["detectability_dB"]) == ~faulty) and faulty.any() and (~faulty).any()
    train = open_split(quick_one_worker, "train")
    i = int(np.flatnonzero(labels["faulty"])[0])
    s = train.scenario(i)
    assert detectability_dB([s], [simulate(s)])[0] == labels["detectability_dB"][i]


def wait_for_chunks(out: Path, at_least: int, timeout: float = 120.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            written = sum(int(zarr.open_group(str(out), mode="r")[f"{s}/written"][:].sum())
                          for s in ("train", "validation", "test"))
            if written >= at_least:
                return
        except Exception:  # noqa: BLE001 - the store may not exist yet
            pass
        time.sleep(0.05)
    raise AssertionError(f"the build did not write {at_least} chunks in {timeout} s")


def test_killed_build_reports_incomplete_and_resumes_to_the_same_data(quick_one_worker, tmp_path, capsys):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "gear_env.cli", "dataset", "build", str(QUICK), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_chunks(out, 2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    info = summary(out)
    assert not info["complete"] and sum(s["missing_chunks"] for s in info["splits"].values()) > 0
    assert main(["dataset", "info", str(out)]) == 0
    assert "INCOMPLETE" in capsys.readouterr().out
    with pytest.raises(ValueError, match="not completely built"):
        open_split(out, "train")
    assert main(["dataset", "info", str(out), "--verify"]) == 1  # not "verified": the store is not whole
    assert f"{out}: incomplete: the build has not finished" in capsys.readouterr().err
    assert len(DatasetSplit(out, "train", require_complete=False)) == 48  # the written chunks stay readable
    assert main(["dataset", "build", str(QUICK), "--out", str(out), "--workers", "1"]) == 0
    assert summary(out)["complete"]
    assert_same_data(quick_one_worker, out)


def test_ood_load_holds_out_what_each_test_set_names(tmp_path):
    """The full benchmark's recipe (its quick twin differs in sizes and window length only): each held-out
    split lies outside the training distribution in the respect its name says, and only there."""
    text = (ROOT / "datasets" / "ood-load.toml").read_text()
    text = text[: text.index("[features.envelope]")]  # the spectrum alone: the splits are what is checked
    for big, small in (("size = 2048", "size = 32"), ("size = 512", "size = 16"), ("size = 256", "size = 8")):
        text = text.replace(big, small)
    recipe = tmp_path / "ood-small.toml"
    recipe.write_text(text)
    build_dataset(recipe, tmp_path / "ood", workers=1)
    split = {s: open_split(tmp_path / "ood", s) for s in ("train", "test", "gearboxes", "severity", "snr",
                                                          "confound_load", "confound_fault")}
    labels = {s: d.labels() for s, d in split.items()}
    train, test = labels["train"], labels["test"]
    assert not set(train["load_family"]) & set(test["load_family"])
    f_train, f_test = train["load_frequency_Hz"], test["load_frequency_Hz"]
    assert np.all((f_test >= 8.0) & (f_test <= 20.0))
    assert not np.any((f_train > 8.0) & (f_train < 20.0))
    assert np.isfinite(f_train).any() and "constant" in set(train["load_family"])
    # Unseen gearboxes: heavier blocks than any training draw, coarser ISO 1328 grades, same teeth.
    mass = {s: [split[s].scenario(i).transmission.gearbox.block1_mass_kg for i in range(len(labels[s]["faulty"]))]
            for s in ("train", "gearboxes")}
    assert min(mass["gearboxes"]) > max(mass["train"])
    assert labels["gearboxes"]["accuracy_grade"].min() > train["accuracy_grade"].max()
    # Incipient faults; noisy records.
    faulty = labels["severity"]["faulty"]
    assert faulty.any() and np.all((labels["severity"]["severity"][faulty] >= 0.05)
                                   & (labels["severity"]["severity"][faulty] <= 0.3))
    snr = [split["snr"].scenario(i).sensor.snr_dB for i in range(16)]
    assert max(snr) <= 10.0 < min(split["train"].scenario(i).sensor.snr_dB for i in range(32))
    # The confound: healthy under sines at a shaft frequency (wheel ~12.3 Hz, pinion ~24.6 Hz), faults under
    # constant loads.
    load, fault = labels["confound_load"], labels["confound_fault"]
    assert not load["faulty"].any() and set(load["load_family"]) == {"sine"}
    f = load["load_frequency_Hz"]
    assert np.all(((f >= 12.0) & (f <= 12.5)) | ((f >= 24.0) & (f <= 25.0)))
    assert fault["faulty"].all() and set(fault["load_family"]) == {"constant"}
    assert set(fault["fault_type"]) <= {"crack", "spall", "breakage"}


BAD_RECIPES = [
    ("colour = 'red'\n", r"unknown key 'colour'"),
    ("[splits.train]\nsize = 'many'\n", r"splits.train.size = 'many' must be of type int"),
    ("[splits.train]\nsize = -3\n", r"splits.train.size = -3 must be >= 1"),
    ("[sampler]\nduration_s = -1.0\n", r"\[sampler\] ScenarioSampler.duration_s = -1.0 is outside"),
    ("[sampler]\nload_families = ['earthquake']\n", r"ScenarioSampler.load_families contains 'earthquake'"),
    ("[features.swvd]\nkind = 'wavelet'\n", r"features.swvd.kind = 'wavelet' must be one of"),
    ("[features.swvd]\nkind = 'swvd'\nn_freqs = 255\n", r"\[features.swvd\] WignerVille.n_freqs = 255 must be even"),
    ("[features.swvd]\nkind = 'swvd'\nwidth = 3\n", r"\[features.swvd\] WignerVille: unknown key 'width'"),
    ("[features.o]\nkind = 'order'\n", r"features.o.revolutions is required"),
    ("[sampler]\nduration_s = 0.03\n[features.o]\nkind = 'order'\nrevolutions = 40\n",
     r"features.o.revolutions = 40 exceeds the 0 whole pinion revolutions a window of split 'train' may hold "
     r"\(0.03 s at 1465 rpm, the motor's speed under the sampler's largest torque\): it needs longer windows"),
    ("[sampler]\nduration_s = 0.25\n[features.o]\nkind = 'order'\nrevolutions = 7\n",
     r"features.o.revolutions = 7 exceeds the 6 whole pinion revolutions .*: at most 6, or longer windows"),
    ("[sampler]\npreset = 'lab'\n[features.o]\nkind = 'order'\nrevolutions = 2\n",
     r"sampler.preset = 'lab' must be one of realistic, paper"),
    ("[sampler.rig.gear]\nmodule_m = 0.002\n[sampler.rig.rating]\nmaterial = 'bronze'\n[features.o]\nkind = 'order'\n"
     "revolutions = 2\n", r"\[sampler.rig\] Rating.material = 'bronze' has no data; known materials"),
    ("seed = [\n", r"not valid TOML"),
]


@pytest.mark.parametrize("extra,match", BAD_RECIPES)
def test_malformed_recipes_name_the_key_and_file_and_leave_nothing(extra, match, tmp_path, capsys):
    base = 'name = "bad"\nseed = 1\n[splits.train]\nsize = 4\n[features.spectrum]\nkind = "spectrum"\n'
    if extra.startswith("[splits.train]"):
        base = base.replace("[splits.train]\nsize = 4\n", "")
    if extra.startswith("[features.swvd]") or extra.startswith("[features.o]"):
        base = base.replace('[features.spectrum]\nkind = "spectrum"\n', "")
    recipe = tmp_path / "bad.toml"
    recipe.write_text(base + extra if not extra.startswith("seed") else extra)
    with pytest.raises(RecipeError, match=match) as err:
        load_recipe(recipe)
    assert str(recipe) in str(err.value)
    out = tmp_path / "never"
    assert main(["dataset", "build", str(recipe), "--out", str(out)]) == 2
    assert str(recipe) in capsys.readouterr().err
    assert not out.exists()


def test_bad_out_targets_are_refused(quick_one_worker, tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["dataset", "build", str(QUICK), "--out", str(a_file)]) == 2
    assert "is a file, not a dataset folder" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    for overwrite in ([], ["--overwrite"]):  # the user's files are never replaced
        assert main(["dataset", "build", str(QUICK), "--out", str(other), *overwrite]) == 2
        assert (f"--out = {other} holds files that are not a gear-env dataset; --overwrite replaces only a dataset"
                in capsys.readouterr().err)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "other"]
        assert (other / "notes.txt").read_text() == "mine"
    changed = tmp_path / "changed.toml"
    changed.write_text(QUICK.read_text().replace("seed = 0", "seed = 1"))
    with pytest.raises(ValueError, match=r"holds a dataset built from a different recipe \('quick'"):
        build_dataset(changed, quick_one_worker, workers=1)
    assert Store.open(quick_one_worker).manifest["seed"] == 0  # untouched
    with pytest.raises(ValueError, match=r"--workers = 0 must be an integer >= 1"):
        build_dataset(QUICK, tmp_path / "zero", workers=0)
    assert not (tmp_path / "zero").exists()


def test_torch_dataset_matches_the_store(quick_one_worker):
    import torch

    split = open_split(quick_one_worker, "train")
    labels = split.labels()
    ds = GearDataset(quick_one_worker, "train", feature="swvd", target="fault_type")
    assert len(ds) == 48
    for i in (0, 7, 8, 47, -1):
        x, y = ds[i]
        assert x.dtype == torch.float32 and tuple(x.shape) == split.feature("swvd").shape[1:]
        np.testing.assert_array_equal(x.numpy(), split.feature("swvd")[i])
        assert int(y) == FAULT_CLASSES.index(labels["fault_type"][i])
    faulty = GearDataset(quick_one_worker, "test", feature="signals", target="faulty", transform=lambda t: 2 * t)
    x, y = faulty[5]
    np.testing.assert_array_equal(x.numpy(), 2 * open_split(quick_one_worker, "test").signals[5])
    assert int(y) == int(open_split(quick_one_worker, "test").labels()["faulty"][5])
    loader = torch.utils.data.DataLoader(ds, batch_size=16, num_workers=0)
    xb, yb = next(iter(loader))
    assert xb.shape == (16, *split.feature("swvd").shape[1:]) and yb.dtype == torch.int64
    with pytest.raises(ValueError, match=r"feature = 'wavelet' is not stored"):
        GearDataset(quick_one_worker, "train", feature="wavelet")
    with pytest.raises(ValueError, match=r"split = 'holdout' is not in the dataset"):
        GearDataset(quick_one_worker, "holdout")
    with pytest.raises(IndexError):
        ds[48]


def test_info_prints_sizes_balance_families_and_completeness(quick_one_worker, capsys):
    assert main(["dataset", "info", str(quick_one_worker), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["complete"] and info["splits"]["train"]["size"] == 48
    s = info["splits"]["train"]
    assert s["healthy"] + s["faulty"] == 48 and sum(s["load_families"].values()) == 48
    assert main(["dataset", "info", str(quick_one_worker)]) == 0
    text = capsys.readouterr().out
    assert "complete" in text and "[validation] 16/16 samples written" in text and "load families" in text
    # Rounded to 3 significant digits, the calibrated labels included.
    lo, mid, hi = s["load_fraction"]
    assert 0.3 <= lo <= mid <= hi <= 1.0 and s["worn"] == 0 and len(s["detectability_dB"]) == 3
    line = next(x for x in text.splitlines() if "load frequency" in x)
    assert f"load {lo:.3g} / {mid:.3g} / {hi:.3g} of rated" in line and "dB" in line
    assert not any(len(token) > 8 and token.replace(".", "").isdigit() for token in line.split())


def test_shipped_recipes_load_by_name_and_an_unknown_name_lists_them(capsys):
    assert load_recipe("quick").text == QUICK.read_text()  # datasets/ is the shipped recipes' folder
    with pytest.raises(RecipeError, match=r"recipe = 'quik' is neither a file nor a shipped recipe; shipped: "
                                          r"\['active-episodes', 'active-levels', 'active-windows', 'machines-quick', "
                                          r"'ood-load', 'ood-quick', 'ood-smoke', 'paper', "
                                          r"'quick', 'rig-32-80', 'severity'\]"):
        load_recipe("quik")
    assert main(["dataset", "build", "quik", "--out", "unused"]) == 2
    assert "neither a file nor a shipped recipe" in capsys.readouterr().err


def test_the_wheel_ships_the_recipes_and_the_benchmark_finds_them_outside_the_checkout(tmp_path):
    """A built wheel holds every recipe; installed from it (into a folder on the path, no dependencies
    needed beyond this environment's), the benchmark's quick preset and ``dataset build NAME`` resolve
    their recipes from the package, not from a checkout."""
    import zipfile

    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(tmp_path)],
                   check=True, cwd=tmp_path)
    (wheel,) = tmp_path.glob("gear_env-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {f"gear_env/recipes/{p.name}" for p in (ROOT / "datasets").glob("*.toml")} <= set(names)
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = ("import gear_env, gear_env.benchmark as b, gear_env.active_benchmark as a; "
            "from gear_env.data import load_recipe; print(gear_env.__file__); "
            "print(b.RECIPES / b.PRESETS['quick']['recipe']); print(load_recipe('quick').name); "
            "print(a.RECIPES / a.PRESETS['quick']['episodes_recipe'])")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=tmp_path,
                         env=os.environ | {"PYTHONPATH": str(site)}).stdout.split()
    assert out[0].startswith(str(site)) and out[1].startswith(str(site)) and Path(out[1]).exists()
    assert out[2] == "quick" and out[3].startswith(str(site)) and Path(out[3]).exists()


def test_overwrite_keeps_what_was_there_until_the_new_store_is_complete(quick_one_worker, tmp_path, monkeypatch):
    """--overwrite builds beside the old dataset and swaps only on success: a build that fails part-way
    leaves the old dataset complete and readable, and the next run resumes the staged store and then
    replaces it."""
    import shutil

    import gear_env.data.build as build

    old = tmp_path / "old"
    shutil.copytree(quick_one_worker, old)
    changed = tmp_path / "changed.toml"
    changed.write_text(QUICK.read_text().replace("seed = 0", "seed = 1"))
    real, calls = build.compute_chunk, []

    def failing(*args):
        calls.append(args)
        if len(calls) == 2:
            raise RuntimeError("worker lost")
        return real(*args)

    monkeypatch.setattr(build, "compute_chunk", failing)
    # The failed chunk reported before the finished ones (the order as_completed may give): they are kept.
    monkeypatch.setattr(build.cf, "as_completed", lambda futures: sorted(futures, key=lambda f: f.exception() is None))
    with pytest.raises(RuntimeError, match="worker lost"):
        build_dataset(changed, old, workers=1, overwrite=True)
    assert Store.open(old).manifest["seed"] == 0 and Store.open(old).complete
    staged = Store.open(tmp_path / ".old.gear-env-build")
    assert not staged.complete and staged.manifest["seed"] == 1
    monkeypatch.setattr(build, "compute_chunk", real)
    monkeypatch.undo()
    done = []
    store = build_dataset(changed, old, workers=1, overwrite=True, progress=lambda d, t: done.append(d))
    assert done[0] > 0  # resumed: the first chunk staged before the failure is kept
    assert store.path == old and store.complete and Store.open(old).manifest["seed"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["changed.toml", "old"]


def test_one_build_per_folder(quick_one_worker, tmp_path, capsys):
    """A build holds a lock beside its folder: a second build is refused, naming the holder; a lock whose
    process is gone (a killed build) is taken over; the lock goes when the build ends."""
    import socket

    lock = quick_one_worker.with_name(f".{quick_one_worker.name}.gear-env-lock")
    lock.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": "now"}))
    try:
        assert main(["dataset", "build", str(QUICK), "--out", str(quick_one_worker)]) == 2
        err = capsys.readouterr().err
        assert f"is being built by another process (pid {os.getpid()} on {socket.gethostname()}" in err
        gone = subprocess.Popen([sys.executable, "-c", "pass"])
        gone.wait()
        lock.write_text(json.dumps({"pid": gone.pid, "host": socket.gethostname(), "since": "then"}))
        assert build_dataset(QUICK, quick_one_worker, workers=1).complete
        assert not lock.exists()
    finally:
        lock.unlink(missing_ok=True)


def test_verify_names_every_damaged_or_missing_chunk_and_the_readers_refuse_them(quick_one_worker, tmp_path,
                                                                                  capsys):
    """Checksums written with each chunk: flipped bytes in a feature chunk, a deleted feature chunk, a
    deleted labels chunk, a truncated chunk and a deleted written flag are each named by
    ``dataset info --verify`` (exit 1), and the readers refuse the split instead of serving zeros or
    defaults; an intact store verifies."""
    import shutil

    assert main(["dataset", "info", str(quick_one_worker), "--verify"]) == 0
    assert "every written chunk matches its checksums" in capsys.readouterr().out
    bad = tmp_path / "bad"
    shutil.copytree(quick_one_worker, bad)

    def chunk_file(array: str, index: int) -> Path:
        files = sorted((bad / array / "c").glob(f"{index}/**/*" if index else "0/**/*"))
        files = [f for f in files if f.is_file()] or [bad / array / "c" / str(index)]
        return files[0]

    flipped = chunk_file("train/features/spectrum", 0)
    raw = bytearray(flipped.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 16] = bytes(b ^ 0xFF for b in raw[len(raw) // 2: len(raw) // 2 + 16])
    flipped.write_bytes(bytes(raw))
    chunk_file("train/features/stft", 1).unlink()
    (bad / "validation" / "labels" / "faulty" / "c" / "0").unlink()
    truncated = chunk_file("test/features/swvd", 0)
    truncated.write_bytes(truncated.read_bytes()[:40])
    (bad / "test" / "written" / "c" / "1").unlink()
    assert main(["dataset", "info", str(bad), "--verify"]) == 1
    err = capsys.readouterr().err
    for expected in ("train chunk 0: features/spectrum", "train chunk 1: features/stft is damaged",
                     "validation chunk 0: labels/faulty is damaged", "test chunk 0: features/swvd",
                     "test chunk 1: its written flag is missing, but the manifest says complete"):
        assert expected in err, (expected, err)
    assert "5 problems" in err
    for split in ("train", "validation", "test"):
        with pytest.raises(ValueError, match=rf"the dataset is damaged: {bad}: {split} chunk"):
            open_split(bad, split)


def test_checksums_that_are_gone_or_do_not_cover_the_arrays_are_refused(quick_one_worker, tmp_path, capsys):
    """A deleted checksums array, an emptied entry and an entry without one array's key: ``verify`` names each
    and every reader refuses the split (none is served unverified)."""
    import shutil

    gone, emptied = tmp_path / "gone", tmp_path / "emptied"
    for copy in (gone, emptied):
        shutil.copytree(quick_one_worker, copy)
    shutil.rmtree(gone / "train" / "checksums")
    sums = zarr.open_group(str(emptied), mode="r+")["validation/checksums"]
    entry = json.loads(str(sums[1]))
    del entry["labels/severity"]
    sums[0], sums[1] = "{}", json.dumps(entry)
    assert main(["dataset", "info", str(gone), "--verify"]) == 1
    assert "train: no checksums (deleted, or built by a gear-env that did not write them)" in capsys.readouterr().err
    with pytest.raises(ValueError, match="the dataset is damaged: .*train: no checksums"):
        open_split(gone, "train")
    assert main(["dataset", "info", str(emptied), "--verify"]) == 1
    err = capsys.readouterr().err
    assert "validation chunk 0: its checksums do not cover features/envelope, features/envelope_order" in err
    assert "validation chunk 1: its checksums do not cover labels/severity (an emptied or edited entry)" in err
    with pytest.raises(ValueError, match="validation chunk 0: its checksums do not cover"):
        GearDataset(emptied, "validation", feature="spectrum")


def test_info_and_verify_report_progress_to_the_end(quick_one_worker, capsys):
    """``summary`` reports each label array it reads and ``verify`` each chunk, counting up to their totals
    (splits x label fields; every chunk of every split); the CLI shows them as progress bars on stderr and
    still ends with its verdict on stdout."""
    store = Store.open(quick_one_worker)
    calls: list[tuple[int, int]] = []
    summary(quick_one_worker, progress=lambda done, total: calls.append((done, total)))
    n_splits = len(store.manifest["splits"])
    assert calls[-1] == (n_splits * len(LABEL_FIELDS),) * 2 and [d for d, _ in calls] == sorted(d for d, _ in calls)
    calls.clear()
    assert store.verify(progress=lambda done, total: calls.append((done, total))) == []
    chunks = sum(-(-size // store.manifest["chunk_size"]) for size in store.manifest["splits"].values())
    assert calls[0] == (0, chunks) and calls[-1] == (chunks, chunks)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert main(["dataset", "info", str(quick_one_worker), "--verify"]) == 0
    out, err = capsys.readouterr()
    assert "verifying" in err and "reading labels" in err and out.rstrip().endswith("matches its checksums")
