"""ocmsweep.models.reader: regular files only, sizes bounded before any decoder allocates.

The MAT v5 files here are built byte by byte from the MAT-File Format specification
(MathWorks, "MAT-File Format", R2024: 128-byte header, tagged data elements, miMATRIX
with array flags / dimensions / name sub-elements, miCOMPRESSED zlib streams), so each
test states exactly what a file declares.
"""

from __future__ import annotations

import io
import os
import struct
import zipfile
import zlib

import h5py
import numpy as np
import pytest
import scipy.io

from ocmsweep.errors import ConfigError
from ocmsweep.models.files import read_arrays
from ocmsweep.models.reader import (check_hdf5, check_mat5, check_zip, file_kind, open_regular,
                                    read_bytes, read_text)

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_COMPRESSED = 1, 5, 6, 9, 14, 15
MX_CELL, MX_DOUBLE = 1, 6


# ---- MAT v5 builder ---------------------------------------------------------------------------

def _pad(b: bytes) -> bytes:
    return b + b"\0" * ((8 - len(b) % 8) % 8)


def _element(mtype: int, data: bytes, declared: int | None = None) -> bytes:
    """A data element: tag (type, byte count) + data padded to 8 bytes."""
    n = len(data) if declared is None else declared
    return struct.pack("<II", mtype, n) + _pad(data)


def _matrix_body(cls: int, dims, name: str, content: bytes) -> bytes:
    flags = _element(MI_UINT32, struct.pack("<II", cls, 0))
    dims_el = _element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims))
    return flags + dims_el + _element(MI_INT8, name.encode()) + content


def _matrix(cls, dims, name, content, declared=None) -> bytes:
    body = _matrix_body(cls, dims, name, content)
    return struct.pack("<II", MI_MATRIX, len(body) if declared is None else declared) + body


def _double(dims, name, values=None, declared_data=None) -> bytes:
    data = b"" if values is None else np.asarray(values, "<f8").tobytes(order="F")
    if declared_data is None:
        return _matrix(MX_DOUBLE, dims, name, _element(MI_DOUBLE, data))
    tag = struct.pack("<II", MI_DOUBLE, declared_data)          # data not present
    return _matrix(MX_DOUBLE, dims, name, tag)


def _mat_file(*variables: bytes, compress: bool = True) -> bytes:
    header = b"MATLAB 5.0 MAT-file, built by test_models_reader".ljust(116, b" ")
    header += b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM"
    out = header
    for v in variables:
        if compress:
            z = zlib.compress(v)
            out += struct.pack("<II", MI_COMPRESSED, len(z)) + z
        else:
            out += v
    return out


def test_mat_builder_is_read_by_scipy(tmp_path):
    """The hand-built format is the one scipy reads (so the attack files below are real)."""
    p = tmp_path / "m.mat"
    cell = _matrix(MX_CELL, (1, 1), "Q", _double((2, 1), "", [1.0, 2.0]))
    p.write_bytes(_mat_file(_double((2, 2), "A", np.eye(2) * 3), cell))
    m = scipy.io.loadmat(p)
    assert m["A"].tolist() == [[3.0, 0.0], [0.0, 3.0]]
    assert m["Q"][0, 0].ravel().tolist() == [1.0, 2.0]
    with open(p, "rb") as fh:
        check_mat5(fh, path=p, key="k", max_bytes=10 ** 6)     # a normal file passes


def test_mat_cell_holding_a_big_array_is_refused_before_scipy_reads_it(tmp_path):
    """A 1x1 cell (whosmat: shape (1, 1), 16 bytes by its header) holding 2e5 doubles."""
    p = tmp_path / "m.mat"
    inner = _double((200_000, 1), "", np.zeros(200_000))
    p.write_bytes(_mat_file(_matrix(MX_CELL, (1, 1), "A", inner)))
    assert scipy.io.whosmat(p) == [("A", (1, 1), "cell")]      # what a header-only check would trust
    assert os.path.getsize(p) < 10_000                          # zeros compress ~1000:1
    with pytest.raises(ConfigError, match=r"model.file: variable 'A' in .*declares 1.6e\+06 "
                                          r"bytes .*more than the 1e\+06 bytes"):
        read_arrays(p, names=["A"], max_bytes=10 ** 6)


def test_mat_declared_data_element_larger_than_the_cap_is_refused_unread(tmp_path):
    """A 2x2 double whose data element declares 1.1e9 bytes (the stream holds none)."""
    p = tmp_path / "m.mat"
    var = _double((2, 2), "A", declared_data=1_100_000_000)
    body_len = len(var) - 8 + 1_100_000_000
    var = struct.pack("<II", MI_MATRIX, body_len) + var[8:]     # outer tag consistent with it
    p.write_bytes(_mat_file(var))
    with pytest.raises(ConfigError, match=r"variable 'A' .*declares 1.1e\+09 bytes \(its "
                                          r"element\), more than the 1.07e\+09"):
        read_arrays(p, names=["A"])


def test_mat_cell_declaring_1e10_cells_in_a_small_element_is_refused(tmp_path):
    """scipy would allocate an object array of 1e10 entries before reading a cell."""
    p = tmp_path / "m.mat"
    p.write_bytes(_mat_file(_matrix(MX_CELL, (100_000, 100_000), "A", b"")))
    with pytest.raises(ConfigError, match=r"variable 'A' .*1e\+10 cells or fields"):
        read_arrays(p, names=["A"])


def test_mat_unnamed_variables_are_not_walked(tmp_path):
    p = tmp_path / "m.mat"
    p.write_bytes(_mat_file(_matrix(MX_CELL, (100_000, 100_000), "big", b""),
                            _double((1, 1), "A", [2.0])))
    assert read_arrays(p, names=["A"])["A"].tolist() == [[2.0]]


# ---- .npz -------------------------------------------------------------------------------------

def _encrypted_npz(path):
    """An .npz whose member carries the 'encrypted' flag (bit 0 of the general purpose flags,
    PKWARE APPNOTE 4.4.4) in its local and central headers."""
    buf = io.BytesIO()
    np.savez(buf, A=np.eye(2))
    raw = bytearray(buf.getvalue())
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = raw.find(sig)
        raw[i + off] |= 0x1
    path.write_bytes(bytes(raw))


def test_npz_with_an_encrypted_member_is_one_line(tmp_path):
    p = tmp_path / "m.npz"
    _encrypted_npz(p)
    with pytest.raises(RuntimeError):                      # what zipfile itself does
        zipfile.ZipFile(p).read("A.npy")
    with pytest.raises(ConfigError, match=r"member 'A.npy' of .*m.npz is encrypted"):
        read_arrays(p, names=["A"])


def test_check_zip_refuses_oversized_members():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("A.npy", b"\0" * 5000)
    with pytest.raises(ConfigError, match="declares 5000 bytes"):
        check_zip(zipfile.ZipFile(buf), path="m.npz", key="k", max_bytes=4999)
    check_zip(zipfile.ZipFile(buf), path="m.npz", key="k", max_bytes=5000)


# ---- regular files only -------------------------------------------------------------------------

def test_fifo_and_devices_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "c.yaml"
    os.mkfifo(fifo)
    for p, kind in ((fifo, "a FIFO"), ("/dev/zero", "a character device"),
                    (tmp_path, "a directory")):
        with pytest.raises(ConfigError, match=f"is {kind}"):
            read_bytes(p, key="CONFIG", max_bytes=100)
    assert file_kind(os.stat(fifo).st_mode) == "a FIFO (named pipe)"


def test_size_cap_and_utf8(tmp_path):
    p = tmp_path / "t.txt"
    p.write_bytes(b"x" * 101)
    with pytest.raises(ConfigError, match="has 101 bytes; at most 100"):
        read_bytes(p, key="k", max_bytes=100)
    p.write_bytes("0 1\n".encode() + b"\xff")
    with pytest.raises(ConfigError, match=r"not a UTF-8 text file \(byte 0xff at offset 4\)"):
        read_text(p, key="k", max_bytes=100)
    with open_regular(p, key="k", max_bytes=100) as fh:
        assert fh.read() == b"0 1\n\xff"


def test_model_file_that_is_a_fifo(tmp_path):
    p = tmp_path / "m.npz"
    os.mkfifo(p)
    with pytest.raises(ConfigError, match=r"model.file: .*m.npz is a FIFO"):
        read_arrays(p, names=["A"])


# ---- HDF5 ---------------------------------------------------------------------------------------

def test_hdf5_external_storage_is_refused_even_into_a_fifo(tmp_path):
    secret = tmp_path / "private.txt"
    secret.write_bytes(b"SECRET" * 10)
    os.mkfifo(tmp_path / "pipe")
    for target in ("private.txt", "pipe"):
        p = tmp_path / f"m_{target}.h5"
        with h5py.File(p, "w") as f:
            f.create_dataset("A", shape=(4,), dtype="f8", external=[(target, 0, 32)])
        with pytest.raises(ConfigError, match="variable 'A' .*keeps its data in an external file"):
            read_arrays(p, names=["A"])


def test_hdf5_virtual_dataset_is_refused(tmp_path):
    with h5py.File(tmp_path / "src.h5", "w") as f:
        f["y"] = np.arange(4.0)
    layout = h5py.VirtualLayout(shape=(4,), dtype="f8")
    layout[:] = h5py.VirtualSource(str(tmp_path / "src.h5"), "y", shape=(4,))
    with h5py.File(tmp_path / "v.h5", "w") as f:
        f.create_virtual_dataset("A", layout)
    with pytest.raises(ConfigError, match="variable 'A' .*virtual dataset"):
        read_arrays(tmp_path / "v.h5", names=["A"])


@pytest.mark.parametrize("make, what", [
    (lambda f: f.create_dataset("d", data=np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])),
     "a compound type"),
    (lambda f: f.create_dataset("d", data=f["x"].ref, dtype=h5py.ref_dtype),
     "an object-reference type"),
    (lambda f: f.create_dataset("d", data=h5py.Empty("f8")), "a null dataspace"),
    (lambda f: f.create_dataset("d", data=np.void(b"abcd")), "an opaque type"),
])
def test_hdf5_non_numeric_types_are_refused(tmp_path, make, what):
    p = tmp_path / "t.h5"
    with h5py.File(p, "w") as f:
        f["x"] = 1.0
        make(f)
    with h5py.File(p, "r") as f:
        check_hdf5(f, path=p, key="RESULT", max_bytes=100, names=["x"])   # only d is bad
        with pytest.raises(ConfigError, match=f"RESULT: variable 'd' .*{what}"):
            check_hdf5(f, path=p, key="RESULT", max_bytes=100)


def test_hdf5_declared_sizes_checked_per_dataset_and_in_all(tmp_path):
    """Three gzip datasets declared at 1.5 GiB each in a file of a few KB (never written)."""
    p = tmp_path / "big.h5"
    with h5py.File(p, "w") as f:
        for k in range(3):
            f.create_dataset(f"d{k}", shape=(3 * 2 ** 27,), dtype="f4", compression="gzip",
                             chunks=(2 ** 16,))
    assert os.path.getsize(p) < 100_000
    with h5py.File(p, "r") as f:
        with pytest.raises(ConfigError, match=r"'d0' .*declares shape \(402653184,\)"):
            check_hdf5(f, path=p, key="RESULT", max_bytes=2 ** 30)
        with pytest.raises(ConfigError, match=r"declare more than 2.15e\+09 bytes in all"):
            check_hdf5(f, path=p, key="RESULT", max_bytes=2 ** 31, max_total=2 ** 31)
