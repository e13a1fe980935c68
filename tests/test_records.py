"""Reading measured records: every format round-trips a known array, and every refusal names the file."""

import gzip

import numpy as np
import pytest
from scipy.io import savemat, wavfile

from gear_env.records import Record, read_record

X = np.column_stack([np.sin(np.arange(50) * 0.3), np.linspace(-2.0, 3.0, 50)])
"""A known record: 50 samples, 2 channels."""


def _text(path, rows, header=None, delimiter=","):
    lines = [header] if header is not None else []
    lines += [delimiter.join(repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_csv_with_and_without_a_header(tmp_path):
    r = read_record(_text(tmp_path / "a.csv", X, "x1,y1"))
    assert isinstance(r, Record) and r.names == ("x1", "y1") and r.sample_rate_Hz is None
    assert r.data.dtype == np.float64 and r.data.shape == (50, 2) and np.array_equal(r.data, X)
    r = read_record(_text(tmp_path / "b.csv", X))
    assert r.names == ("0", "1") and np.array_equal(r.data, X)
    assert np.array_equal(r.channel("1"), X[:, 1]) and np.array_equal(r.channel(0), X[:, 0])
    np.savetxt(tmp_path / "c.csv", X, delimiter=",", header="x1,y1")  # numpy's "# x1,y1" header
    assert read_record(tmp_path / "c.csv").names == ("x1", "y1")
    _text(tmp_path / "d.csv", X, '"x1", "y1"', delimiter=", ")  # quoted names, a space after the comma
    r = read_record(tmp_path / "d.csv")
    assert r.names == ("x1", "y1") and np.array_equal(r.data, X)
    (tmp_path / "e.csv").write_text("x1,y1,\n1,2,\n3,4,\n")  # a spreadsheet's trailing delimiter
    r = read_record(tmp_path / "e.csv")
    assert r.names == ("x1", "y1") and np.array_equal(r.data, [[1.0, 2.0], [3.0, 4.0]])


@pytest.mark.parametrize("delimiter", [";", "\t", " ", "   "], ids=["semicolon", "tab", "space", "spaces"])
def test_csv_delimiters(delimiter, tmp_path):
    r = read_record(_text(tmp_path / "a.txt", X, delimiter.join(["x1", "y1"]), delimiter))
    assert r.names == ("x1", "y1") and np.array_equal(r.data, X)


def test_semicolons_with_decimal_commas(tmp_path):
    (tmp_path / "eu.csv").write_text("x1;y1\n1,5;-2,25\n3,0;4\n")
    assert np.array_equal(read_record(tmp_path / "eu.csv").data, [[1.5, -2.25], [3.0, 4.0]])


def test_a_time_column_gives_the_rate_and_is_not_a_channel(tmp_path):
    t = np.arange(50) / 12800.0
    r = read_record(_text(tmp_path / "t.csv", np.column_stack([t, X]), "time [s],x1,y1"))
    assert r.names == ("x1", "y1") and np.array_equal(r.data, X)
    assert r.sample_rate_Hz == pytest.approx(12800.0, rel=1e-9)
    t[10] += 0.5 / 12800.0
    with pytest.raises(ValueError, match=r"t2.csv: the time column 'time' is not uniformly sampled"):
        read_record(_text(tmp_path / "t2.csv", np.column_stack([t, X]), "time,x1,y1"))


def test_gzip_by_suffix_and_by_magic_bytes(tmp_path):
    text = _text(tmp_path / "a.csv", X, "x1,y1").read_bytes()
    (tmp_path / "a.csv.gz").write_bytes(gzip.compress(text))
    r = read_record(tmp_path / "a.csv.gz")  # today: "'utf-8' codec can't decode byte 0x8b"
    assert r.names == ("x1", "y1") and np.array_equal(r.data, X) and r.path == tmp_path / "a.csv.gz"
    (tmp_path / "named.csv").write_bytes(gzip.compress(text))  # gzip content under a .csv name
    assert np.array_equal(read_record(tmp_path / "named.csv").data, X)
    (tmp_path / "bare.gz").write_bytes(gzip.compress(text))  # no inner suffix: sniffed as text
    assert np.array_equal(read_record(tmp_path / "bare.gz").data, X)
    with pytest.raises(ValueError, match=r"channel 'z9'|--channel = 'z9' is not a channel of .*a.csv.gz"):
        read_record(tmp_path / "a.csv.gz", channels=["z9"])


def test_npy(tmp_path):
    np.save(tmp_path / "one.npy", X[:, 0])
    r = read_record(tmp_path / "one.npy")
    assert r.data.shape == (50, 1) and r.names == ("0",) and np.array_equal(r.data[:, 0], X[:, 0])
    np.save(tmp_path / "two.npy", X.astype(np.float32))
    r = read_record(tmp_path / "two.npy")
    assert r.data.dtype == np.float64 and np.allclose(r.data, X, rtol=1e-6)
    np.save(tmp_path / "three.npy", np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match=r"three.npy: an NPY record must be \(samples,\) or \(samples, channels\)"):
        read_record(tmp_path / "three.npy")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match=r"obj.npy: cannot be read as an NPY file"):
        read_record(tmp_path / "obj.npy")


def test_npz_one_array_or_named_channels_and_a_rate(tmp_path):
    np.savez(tmp_path / "one.npz", data=X, fs=np.float64(25600.0))
    r = read_record(tmp_path / "one.npz")
    assert np.array_equal(r.data, X) and r.names == ("0", "1") and r.sample_rate_Hz == 25600.0
    np.savez(tmp_path / "named.npz", x1=X[:, 0], y1=X[:, 1], sample_rate_Hz=20000.0, rpm=1320.0,
             note=np.array("bench 3"))
    r = read_record(tmp_path / "named.npz")
    assert r.names == ("x1", "y1") and np.array_equal(r.data, X) and r.sample_rate_Hz == 20000.0
    assert r.scalars == {"rpm": 1320.0}  # the string is not a channel
    np.savez(tmp_path / "ragged.npz", x1=X[:, 0], y1=X[:10, 1])
    with pytest.raises(ValueError, match=r"ragged.npz: the NPZ file holds several arrays .* 1-D arrays of equal"):
        read_record(tmp_path / "ragged.npz")
    np.savez(tmp_path / "badrate.npz", x=X, fs=-1.0)
    with pytest.raises(ValueError, match=r"badrate.npz: the sampling rate fs = -1.0 must be a positive number"):
        read_record(tmp_path / "badrate.npz")


@pytest.mark.parametrize("dtype,scale", [(np.int16, 2**15), (np.int32, 2**31), (np.uint8, None),
                                         (np.float32, 1.0)])
def test_wav_scaling_and_rate(dtype, scale, tmp_path):
    if scale is None:  # unsigned 8-bit: offset 128
        pcm = np.array([[0, 128], [255, 64]], dtype=np.uint8)
        expected = (pcm.astype(float) - 128.0) / 128.0
    elif dtype == np.float32:
        pcm = (X * 0.25).astype(np.float32)
        expected = pcm.astype(float)
    else:
        pcm = np.array([[np.iinfo(dtype).min, 0], [np.iinfo(dtype).max, scale // 2]], dtype=dtype)
        expected = pcm.astype(float) / scale
    wavfile.write(tmp_path / "a.wav", 44100, pcm)
    r = read_record(tmp_path / "a.wav")
    assert r.sample_rate_Hz == 44100.0 and r.data.shape == pcm.shape
    assert np.array_equal(r.data, expected)
    assert np.all(r.data >= -1.0) and np.all(r.data < 1.0 + (dtype == np.float32))


def test_a_wav_header_of_zero_channels_is_named_not_a_zero_division(tmp_path):
    wavfile.write(tmp_path / "ok.wav", 20000, (X[:, 0] * 1000).astype(np.int16))
    raw = bytearray((tmp_path / "ok.wav").read_bytes())
    raw[22:24] = b"\x00\x00"  # the fmt chunk's channel count
    (tmp_path / "zero.wav").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=r"zero.wav: the WAV header declares 0 channels or a block size of 0"):
        read_record(tmp_path / "zero.wav")


def test_mat_with_fs_and_a_matrix(tmp_path):
    savemat(tmp_path / "a.mat", {"DE_time": X[:, :1], "FE_time": X[:, 1:], "fs": 12000.0, "RPM": 1797.0})
    r = read_record(tmp_path / "a.mat")  # column vectors, as MATLAB saves them
    assert r.names == ("DE_time", "FE_time") and np.array_equal(r.data, X) and r.sample_rate_Hz == 12000.0
    assert r.scalars == {"RPM": 1797.0}
    savemat(tmp_path / "m.mat", {"acc": X, "Fs": 5000})
    r = read_record(tmp_path / "m.mat")
    assert np.array_equal(r.data, X) and r.sample_rate_Hz == 5000.0
    savemat(tmp_path / "row.mat", {"x": X[:, 0][None, :]})  # a row vector
    assert read_record(tmp_path / "row.mat").names == ("x",)


def test_a_v73_mat_file_is_refused_with_the_way_out(tmp_path):
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    (tmp_path / "new.mat").write_bytes(header.ljust(512, b" ") + b"\x89HDF\r\n\x1a\n" + bytes(64))
    with pytest.raises(ValueError, match=r"new.mat: a MATLAB v7.3 file \(HDF5\).*'-v7'"):
        read_record(tmp_path / "new.mat")


def test_unsupported_formats_list_what_is_supported(tmp_path):
    (tmp_path / "a.xlsx").write_bytes(b"PK\x03\x04")
    with pytest.raises(ValueError, match=r"a.xlsx: unsupported format .xlsx; supported: CSV.*NPY.*NPZ.*WAV.*MAT"):
        read_record(tmp_path / "a.xlsx")
    (tmp_path / "bin.csv").write_bytes(b"\x00\x01\x02")
    with pytest.raises(ValueError, match=r"bin.csv: binary content"):
        read_record(tmp_path / "bin.csv")
    (tmp_path / "bad.npz").write_bytes(b"PK not a zip")
    with pytest.raises(ValueError, match=r"bad.npz: cannot be read as an NPZ file"):
        read_record(tmp_path / "bad.npz")
    (tmp_path / "bad.gz").write_bytes(b"\x1f\x8b truncated")
    with pytest.raises(ValueError, match=r"bad.gz: cannot be read as a gzip file"):
        read_record(tmp_path / "bad.gz")


def test_non_finite_values_name_the_file_channel_and_sample(tmp_path):
    (tmp_path / "nan.csv").write_text("x1,y1\n1.0,2.0\n3.0,nan\n4.0,inf\n")
    with pytest.raises(ValueError, match=r"nan.csv: channel 'y1' holds a non-finite value \(nan\) at sample 1 "
                                         r"\(0-based; 2 such sample"):
        read_record(tmp_path / "nan.csv")
    assert np.array_equal(read_record(tmp_path / "nan.csv", channels=["x1"]).data[:, 0], [1.0, 3.0, 4.0])
    (tmp_path / "huge.csv").write_text("1e400\n")  # an overflow reads as inf
    with pytest.raises(ValueError, match=r"huge.csv: channel '0' holds a non-finite value \(inf\) at sample 0"):
        read_record(tmp_path / "huge.csv")


def test_ragged_and_non_numeric_tables_name_the_line(tmp_path):
    (tmp_path / "ragged.csv").write_text("x1,y1\n1,2\n3\n")
    with pytest.raises(ValueError, match=r"ragged.csv: line 3 has 1 field\(s\) where the first data row \(line 2\) "
                                         r"has 2: a ragged table"):
        read_record(tmp_path / "ragged.csv")
    (tmp_path / "text.csv").write_text("x1\n1\nabc\n")
    with pytest.raises(ValueError, match=r"text.csv: line 3 holds 'abc', not a number"):
        read_record(tmp_path / "text.csv")
    (tmp_path / "header.csv").write_text("a,b,c\n1,2\n")
    with pytest.raises(ValueError, match=r"header.csv: the header has 3 name\(s\)"):
        read_record(tmp_path / "header.csv")
    (tmp_path / "empty.csv").write_text("x1,y1\n")
    with pytest.raises(ValueError, match=r"empty.csv: the file holds a header but no data rows"):
        read_record(tmp_path / "empty.csv")


def test_channels_by_name_or_index_and_missing_ones(tmp_path):
    r = read_record(_text(tmp_path / "a.csv", X, "x1,y1"))
    both = r.select(["y1", 0])
    assert both.names == ("y1", "x1") and np.array_equal(both.data, X[:, ::-1])
    assert r.select("1").names == ("y1",)
    with pytest.raises(ValueError, match=r"--channel = 'z9' is not a channel of .*a.csv; its channels are "
                                         r"\['x1', 'y1'\]"):
        r.select(["z9"])
    with pytest.raises(ValueError, match=r"--channel = '5' is out of range: .*a.csv has 2 channel\(s\)"):
        read_record(tmp_path / "a.csv", channels=["5"])
    with pytest.raises(ValueError, match=r"names a channel twice"):
        r.select(["x1", "0"])
    with pytest.raises(ValueError, match=r"SIGNAL = .*missing.csv does not exist"):
        read_record(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match=r"--shaft-speed = .* is a folder, not a regular file"):
        read_record(tmp_path, what="--shaft-speed")
