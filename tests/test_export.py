"""Parquet export: every label and feature of every split back as stored, through the CLI; bad names refused."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from gear_env.cli import main
from gear_env.data import LABEL_FIELDS, open_split
from gear_env.data.export import export_parquet, read_feature


def test_the_parquet_files_hold_what_the_store_holds(small_dataset, tmp_path, capsys):
    features = ["--features", "spectrum,stft,signals"]
    assert main(["dataset", "export", str(small_dataset), "--out", str(tmp_path / "pq"), *features]) == 0
    out = capsys.readouterr().out
    assert f"{tmp_path / 'pq' / 'train.parquet'}: " in out and "test.parquet" in out
    for split, size in (("train", 10), ("test", 4)):
        path = tmp_path / "pq" / f"{split}.parquet"
        table = pq.read_table(path)
        stored = open_split(small_dataset, split)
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


def test_bad_names_are_refused_and_a_failed_export_leaves_no_file(small_dataset, tmp_path, capsys, monkeypatch):
    export = ["dataset", "export", str(small_dataset), "--out", str(tmp_path / "a")]
    assert main([*export, "--splits", "train,nosuch"]) == 2
    assert "--splits = 'train,nosuch' must name splits of" in capsys.readouterr().err
    assert main([*export, "--features", "swvd"]) == 2
    assert "--features = 'swvd' must name what" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["dataset", "export", str(small_dataset), "--out", str(tmp_path / "file")]) == 2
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
        export_parquet(small_dataset, tmp_path / "b")
    assert list((tmp_path / "b").iterdir()) == []  # neither train.parquet nor its partial file
