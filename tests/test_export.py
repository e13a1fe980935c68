"""Parquet export: every label and feature of every split back as stored, through the CLI; bad names refused."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from gear_env.cli import main
from gear_env.data import LABEL_FIELDS, build_dataset, open_split
from gear_env.data.export import export_parquet, read_feature

TINY = """
name = "tiny"
seed = 3
chunk_size = 4
store_signals = true
[sampler]
duration_s = 0.1
fault_probability = 0.5
[sampler.solver]
warmup_s = 0.05
[splits.train]
size = 10
[splits.test]
size = 4
[features.spectrum]
kind = "spectrum"
segment_length = 512
[features.stft]
kind = "stft"
window_length = 128
hop = 32
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    (root / "tiny.toml").write_text(TINY)
    build_dataset(root / "tiny.toml", root / "data", workers=1)
    return root / "data"


def test_the_parquet_files_hold_what_the_store_holds(tiny, tmp_path, capsys):
    argv = ["dataset", "export", str(tiny), "--out", str(tmp_path / "pq"), "--features", "spectrum,stft,signals"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"{tmp_path / 'pq' / 'train.parquet'}: " in out and "test.parquet" in out
    for split, size in (("train", 10), ("test", 4)):
        path = tmp_path / "pq" / f"{split}.parquet"
        table = pq.read_table(path)
        stored = open_split(tiny, split)
        assert table.num_rows == size and table.column_names == [*LABEL_FIELDS, "spectrum", "stft", "signals"]
        labels = stored.labels()
        for name in LABEL_FIELDS:  # every label, NaN where the store has NaN
            got = np.asarray(table.column(name).to_pylist(), dtype=labels[name].dtype)
            assert np.array_equal(got, labels[name], equal_nan=got.dtype.kind == "f"), name
        for name in ("spectrum", "stft"):
            values, axes = read_feature(path, name)
            np.testing.assert_array_equal(values, stored.feature(name)[:])
            assert axes.keys() == stored.axes(name).keys()
            for k, v in stored.axes(name).items():
                np.testing.assert_array_equal(axes[k], v)
        np.testing.assert_array_equal(read_feature(path, "signals")[0], stored.signals[:])
        meta = json.loads(table.schema.metadata[b"gear_env"])
        assert meta["split"] == split and meta["manifest"]["recipe_name"] == "tiny"
        assert meta["manifest"]["recipe_sha256"] == stored.store.manifest["recipe_sha256"]
    assert sorted(p.name for p in (tmp_path / "pq").iterdir()) == ["test.parquet", "train.parquet"]


def test_bad_names_are_refused_and_a_failed_export_leaves_no_file(tiny, tmp_path, capsys, monkeypatch):
    assert main(["dataset", "export", str(tiny), "--out", str(tmp_path / "a"), "--splits", "train,nosuch"]) == 2
    assert "--splits = 'train,nosuch' must name splits of" in capsys.readouterr().err
    assert main(["dataset", "export", str(tiny), "--out", str(tmp_path / "a"), "--features", "swvd"]) == 2
    assert "--features = 'swvd' must name what" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["dataset", "export", str(tiny), "--out", str(tmp_path / "file")]) == 2
    assert "is a file: give the folder" in capsys.readouterr().err
    import pyarrow.parquet

    real, calls = pyarrow.parquet.ParquetWriter.write_table, []

    def failing(self, table, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # the second chunk: the disk is full
            raise OSError(28, "No space left on device")
        return real(self, table, *args, **kwargs)

    monkeypatch.setattr(pyarrow.parquet.ParquetWriter, "write_table", failing)
    with pytest.raises(OSError, match="No space left"):
        export_parquet(tiny, tmp_path / "b")
    assert list((tmp_path / "b").iterdir()) == []  # neither train.parquet nor its partial file
