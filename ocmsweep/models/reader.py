"""The one reader of untrusted files: regular files only, sizes bounded before anything is decoded.

Every file ocmsweep opens for reading — the config, model files, command-sample files, result
files given to ``export`` or ``--resume`` — goes through :func:`open_regular`:

* it is opened with ``O_NONBLOCK`` and checked with ``fstat`` on the open descriptor, so a
  FIFO, a device (``/dev/zero``), a socket or a directory is refused at once, never read
  (a FIFO would block the open or the read forever; ``/dev/zero`` never ends);
* its size is checked against a cap before a byte is read, and reads never take more than
  the cap (a file that grows while it is read is refused too);
* the descriptor is handed to the decoder (h5py, scipy, numpy, zipfile), so the file
  checked is the file decoded.

The container formats declare sizes that a decoder trusts; they are checked first:
:func:`check_zip` (``.npz``: encrypted, unknown compression or oversized members),
:func:`check_mat5` (MATLAB v5: every element, cell and struct field, nested, without
decompressing the data) and :func:`check_hdf5` (HDF5: datasets with external or virtual
storage — bytes of *another* file — or a non-numeric, non-string type, null dataspaces,
declared sizes, attribute sizes and decodability).

Examples
--------
>>> import os, tempfile
>>> d = tempfile.mkdtemp()
>>> p = os.path.join(d, "c.yaml")
>>> with open(p, "w") as fh:
...     _ = fh.write("name: demo\\n")
>>> read_text(p, key="CONFIG", max_bytes=100)
'name: demo\\n'
>>> os.mkfifo(os.path.join(d, "fifo.yaml"))
>>> read_text(os.path.join(d, "fifo.yaml"), key="CONFIG", max_bytes=100)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
ocmsweep.errors.ConfigError: CONFIG: ...fifo.yaml is a FIFO (named pipe), not a regular file; ...
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import stat
import struct
import zipfile
import zlib
from pathlib import Path
from typing import BinaryIO, Iterator

import numpy as np

from ..errors import ConfigError

__all__ = ["open_regular", "read_bytes", "read_text", "check_zip", "check_mat5",
           "check_hdf5", "file_kind"]

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISDIR, "a directory"))


def file_kind(mode: int) -> str:
    """What a ``st_mode`` is, in words (``"a FIFO (named pipe)"``, ``"a regular file"``).

    Parameters
    ----------
    mode : int
        ``os.stat(...).st_mode``.

    Examples
    --------
    >>> import os
    >>> file_kind(os.stat("/dev/null").st_mode)
    'a character device'
    """
    for test, name in _KINDS:
        if test(mode):
            return name
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


@contextlib.contextmanager
def open_regular(path, *, key: str, max_bytes: int, what: str = "file") -> Iterator[BinaryIO]:
    """Open ``path`` for reading if it is a regular file of at most ``max_bytes``.

    Opened with ``O_NONBLOCK`` (a FIFO's open does not wait for a writer) and checked with
    ``fstat`` on the descriptor; ``O_NONBLOCK`` is then cleared for the decoder.

    Parameters
    ----------
    path : str or Path
    key : str
        Config key or option of the error messages (``model.file``, ``CONFIG``).
    max_bytes : int
        Largest accepted size [bytes].
    what : str
        What the file is, for messages (``config file``, ``command file``).

    Yields
    ------
    file
        The open binary file (closed when the ``with`` block ends).

    Raises
    ------
    ConfigError
        Missing or unreadable file, not a regular file, larger than ``max_bytes``.
    """
    path = Path(path)
    subject = _subject(path, key, what)
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        where = what if key == str(path) else f"{what} {str(path)!r}"
        raise ConfigError(f"cannot read {where}: {exc.strerror}", key=key) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{subject} is {file_kind(st.st_mode)}, not a regular file; "
                              f"give a regular {what}", key=key)
        if st.st_size > max_bytes:
            raise ConfigError(f"{subject} has {st.st_size} bytes; at most {max_bytes} are read",
                              key=key)
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        fh = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with fh:
        yield fh


def read_bytes(path, *, key: str, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (see :func:`open_regular`).

    Parameters
    ----------
    path : str or Path
    key : str
        Error key.
    max_bytes : int
        Largest accepted size [bytes]; never more is read.
    what : str
        What the file is, for messages.

    Examples
    --------
    >>> read_bytes("/dev/zero", key="CONFIG", max_bytes=10)     # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: CONFIG: /dev/zero is a character device, not a regular file; ...
    """
    subject = _subject(path, key, what)
    with open_regular(path, key=key, max_bytes=max_bytes, what=what) as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise ConfigError(f"cannot read {subject}: {exc.strerror}", key=key) from None
    if len(data) > max_bytes:
        raise ConfigError(f"{subject} grew past {max_bytes} bytes while it was read", key=key)
    return data


def read_text(path, *, key: str, max_bytes: int, what: str = "file") -> str:
    """UTF-8 text of a regular file (:func:`read_bytes`), without NUL bytes.

    Parameters
    ----------
    path : str or Path
    key : str
        Error key.
    max_bytes : int
        Largest accepted size [bytes].
    what : str
        What the file is, for messages.

    Raises
    ------
    ConfigError
        As :func:`read_bytes`; not UTF-8 (the byte and its offset) or a NUL byte.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "latin1.txt")
    >>> with open(p, "wb") as fh:
    ...     _ = fh.write("0 1\\n# caf\\xe9\\n".encode("latin-1"))
    >>> read_text(p, key="cmd.file", max_bytes=100)    # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: cmd.file: ...latin1.txt is not a UTF-8 text file (byte 0xe9 at offset 9)
    """
    raw = read_bytes(path, key=key, max_bytes=max_bytes, what=what)
    subject = _subject(path, key, what)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{subject} is not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at "
                          f"offset {exc.start})", key=key) from None
    if "\x00" in text:
        raise ConfigError(f"{subject} is not a text file (NUL byte at offset "
                          f"{text.index(chr(0))})", key=key)
    return text


def _subject(path, key: str, what: str) -> str:
    """The file as named in a message: "the config file" when the key is its path already."""
    return f"the {what}" if key == str(path) else str(path)


# ---- .npz (zip) ----------------------------------------------------------------------------


def check_zip(zf: zipfile.ZipFile, *, path, key: str, max_bytes: int,
              names=None) -> None:
    """Refuse a zip archive whose members (those in ``names``, default all) cannot be read safely.

    Encrypted members, compression other than stored/deflate, and a member whose
    uncompressed size exceeds ``max_bytes`` are refused before anything is decompressed.

    Parameters
    ----------
    zf : zipfile.ZipFile
    path : str or Path
        For messages.
    key : str
        Error key.
    max_bytes : int
        Largest uncompressed member [bytes].
    names : iterable of str, optional
        Member names to check (default: every member).

    Examples
    --------
    >>> import io
    >>> buf = io.BytesIO()
    >>> with zipfile.ZipFile(buf, "w") as z:
    ...     z.writestr("A.npy", b"x" * 100)
    >>> check_zip(zipfile.ZipFile(buf), path="m.npz", key="model.file", max_bytes=10)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.file: member 'A.npy' of m.npz declares 100 bytes, more than the 10 bytes read per variable
    """
    wanted = None if names is None else set(names)
    for info in zf.infolist():
        if wanted is not None and info.filename not in wanted:
            continue
        if info.flag_bits & 0x1:
            raise ConfigError(f"member {info.filename!r} of {path} is encrypted", key=key)
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ConfigError(f"member {info.filename!r} of {path} uses an unsupported "
                              f"compression (method {info.compress_type})", key=key)
        if info.file_size > max_bytes:
            raise ConfigError(f"member {info.filename!r} of {path} declares {info.file_size} "
                              f"bytes, more than the {max_bytes} bytes read per variable",
                              key=key)


# ---- MATLAB v5 ------------------------------------------------------------------------------

_MI_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
_MI_MATRIX, _MI_COMPRESSED = 14, 15
_MX_CELL, _MX_STRUCT, _MX_OBJECT, _MX_CHAR, _MX_SPARSE = 1, 2, 3, 4, 5
_MX_ITEM = {6: 8, 7: 4, 8: 1, 9: 1, 10: 2, 11: 2, 12: 4, 13: 4, 14: 8, 15: 8}
_MAX_DEPTH = 64


class _Stream:
    """Sequential reader over raw bytes or a zlib stream; ``skip`` never keeps data."""

    def __init__(self, fh, length: int, compressed: bool):
        self.fh, self.left, self.z = fh, length, zlib.decompressobj() if compressed else None
        self.buf = b""

    def _fill(self, n: int) -> None:
        while len(self.buf) < n:
            if self.z is None:
                chunk = self.fh.read(min(self.left, max(n - len(self.buf), 1 << 16)))
                self.left -= len(chunk)
                if not chunk:
                    raise ValueError("truncated element")
                self.buf += chunk
                continue
            if self.z.unconsumed_tail:
                src = self.z.unconsumed_tail
            else:
                src = self.fh.read(min(self.left, 1 << 16))
                self.left -= len(src)
                if not src:
                    raise ValueError("truncated compressed element")
            try:
                self.buf += self.z.decompress(src, max(n - len(self.buf), 1 << 16))
            except zlib.error as exc:
                raise ValueError(f"bad compressed data ({exc})") from None
            if self.z.eof and len(self.buf) < n:
                raise ValueError("compressed element ends early")

    def read(self, n: int) -> bytes:
        self._fill(n)
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def skip(self, n: int) -> None:
        while n > 0:
            k = min(n, 1 << 20)
            self.read(k)
            n -= k


def check_mat5(fh: BinaryIO, *, path, key: str, max_bytes: int, names=None) -> None:
    """Walk a MATLAB v5 file's elements and refuse declared sizes above ``max_bytes``.

    Every top-level variable in ``names`` (default all) is walked: its element size, the
    product of its dimensions times the element size of its class, and, for cell arrays
    and structs, every nested element (each cell needs at least its 8-byte tag, so a
    1e10-cell array declared in a small element is refused before scipy allocates it).
    Compressed variables are decompressed in bounded pieces and discarded; nothing is
    kept.  ``fh`` is rewound to the start afterwards.

    Parameters
    ----------
    fh : binary file
        Open at any position; a MATLAB 5.0 MAT-file.
    path : str or Path
        For messages.
    key : str
        Error key.
    max_bytes : int
        Largest declared variable or element [bytes].
    names : iterable of str, optional
        Variables to check (others are skipped by their tag).

    Raises
    ------
    ConfigError
        Naming the variable and its declared size.
    ValueError
        For a malformed or truncated file.

    Examples
    --------
    >>> import io, scipy.io
    >>> buf = io.BytesIO()
    >>> scipy.io.savemat(buf, {"A": np.eye(3)}, do_compression=True)
    >>> check_mat5(buf, path="m.mat", key="model.file", max_bytes=1000)
    >>> check_mat5(buf, path="m.mat", key="model.file", max_bytes=50)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.file: variable 'A' in m.mat declares 120 bytes (its element), more than the 50 bytes read per variable
    """
    wanted = None if names is None else set(names)
    fh.seek(0, os.SEEK_END)
    total = fh.tell()
    fh.seek(0)
    header = fh.read(128)
    if len(header) < 128:
        raise ValueError("not a MAT-file (short header)")
    endian = "<" if header[126:128] == b"IM" else ">" if header[126:128] == b"MI" else None
    if endian is None:
        raise ValueError("not a MAT-file (bad endian indicator)")
    pos = 128
    while pos + 8 <= total:
        fh.seek(pos)
        mtype, nbytes = struct.unpack(endian + "II", fh.read(8))
        if pos + 8 + nbytes > total:
            raise ValueError("a variable runs past the end of the file")
        nxt = pos + 8 + nbytes + ((8 - nbytes % 8) % 8 if mtype != _MI_COMPRESSED else 0)
        if mtype in (_MI_MATRIX, _MI_COMPRESSED):
            s = _Stream(fh, nbytes, compressed=(mtype == _MI_COMPRESSED))
            if mtype == _MI_COMPRESSED:
                mtype, nbytes = struct.unpack(endian + "II", s.read(8))
                if mtype != _MI_MATRIX:
                    raise ValueError("a compressed element that is not a matrix")
            _check_matrix(s, nbytes, endian, path, key, max_bytes, wanted, 0, None)
        pos = nxt
    fh.seek(0)


def _sub(s: _Stream, endian: str, limit: int):
    """(type, payload) of a sub-element, small-element format included."""
    head = s.read(8)
    mtype, nbytes = struct.unpack(endian + "II", head)
    if mtype >> 16:                                    # small data element: 4 bytes inline
        return mtype & 0xFFFF, head[4:4 + (mtype >> 16)], 8
    pad = (8 - nbytes % 8) % 8
    if nbytes + 8 > limit:
        raise ValueError("a sub-element runs past its matrix")
    data = s.read(nbytes)
    s.read(pad)
    return mtype, data, 8 + nbytes + pad


def _check_matrix(s, nbytes, endian, path, key, max_bytes, wanted, depth, top):
    """Walk one miMATRIX element of ``nbytes`` (its tag already read)."""
    def refuse(declared, what=""):
        raise ConfigError(f"variable {top!r} in {path} declares {declared:.3g} bytes{what}, "
                          f"more than the {max_bytes:.3g} bytes read per variable", key=key)

    if depth > _MAX_DEPTH:
        raise ValueError("cells nested too deeply")
    if nbytes == 0:
        return
    left = nbytes
    _, flags, k1 = _sub(s, endian, left)
    _, dims_raw, k2 = _sub(s, endian, left - k1)
    _, name_raw, k3 = _sub(s, endian, left - k1 - k2)
    used = k1 + k2 + k3
    if depth == 0:
        top = name_raw.decode("latin-1")
    if wanted is not None and top not in wanted:
        return                                    # the caller seeks to the next variable
    if nbytes > max_bytes:
        refuse(nbytes, " (its element)")
    if len(flags) < 4 or len(dims_raw) % 4:
        raise ValueError("malformed array flags or dimensions")
    cls = struct.unpack(endian + "I", flags[:4])[0] & 0xFF
    dims = struct.unpack(endian + f"{len(dims_raw) // 4}i", dims_raw)
    if any(d < 0 for d in dims):
        raise ValueError("negative dimension")
    count = math.prod(dims)
    left = nbytes - used
    if cls in (_MX_CELL, _MX_STRUCT, _MX_OBJECT):
        if cls == _MX_OBJECT:
            left -= _sub(s, endian, left)[2]
        n_fields = 1
        if cls != _MX_CELL:
            _, flen, k1 = _sub(s, endian, left)
            _, fnames, k2 = _sub(s, endian, left - k1)
            left -= k1 + k2
            width = struct.unpack(endian + "i", flen[:4])[0] if len(flen) >= 4 else 0
            n_fields = len(fnames) // width if width > 0 else 0
        n_elem = count * n_fields
        if n_elem * 8 > max(left, 0) or n_elem * 16 > max_bytes:
            refuse(n_elem * 16, f" ({n_elem:.3g} cells or fields)")
        for _ in range(n_elem):
            mtype, inner = struct.unpack(endian + "II", s.read(8))
            if mtype != _MI_MATRIX or inner + 8 > left:
                raise ValueError("a cell or field element runs past its matrix")
            left -= 8 + inner
            _check_matrix(s, inner, endian, path, key, max_bytes, wanted, depth + 1, top)
        if left > 0 and depth:
            s.skip(left)
        return
    itemsize = 1 if cls == _MX_SPARSE else _MX_ITEM.get(cls, 2 if cls == _MX_CHAR else 8)
    if cls != _MX_SPARSE and count * itemsize > max_bytes:
        refuse(count * itemsize)
    if depth:                                     # nested: move on to the next element
        s.skip(max(0, left))


# ---- HDF5 -----------------------------------------------------------------------------------


def check_hdf5(f, *, path, key: str, max_bytes: int, names=None,
               max_total: int | None = None, matlab_complex: bool = False) -> list:
    """Refuse an HDF5 file whose datasets cannot be read safely; return the dataset names.

    Checked for every dataset in ``names`` (default all) before any data is read: no
    external storage (``H5Pset_external``: raw bytes kept in another file, possibly a FIFO
    or a private file) and no virtual layout (data mapped from other files); a numeric,
    boolean or string type (compound, reference, opaque, array and variable-length
    non-string types are refused; with ``matlab_complex`` a ``real``/``imag`` compound is
    passed through for the caller to refuse as complex); a real dataspace (not null);
    declared shape x item size at most ``max_bytes`` and, summed, at most ``max_total``.
    External links are refused too.

    Parameters
    ----------
    f : h5py.File
    path : str or Path
        For messages.
    key : str
        Error key.
    max_bytes : int
        Largest declared dataset [bytes].
    names : iterable of str, optional
        Dataset paths (without the leading ``/``) to check; default all.
    max_total : int, optional
        Largest sum of the checked datasets' declared sizes [bytes].
    matlab_complex : bool
        Let MATLAB's complex compound through (the model reader names it).

    Returns
    -------
    list of str
        Every dataset path in the file (checked or not), in visiting order.

    Examples
    --------
    >>> import h5py, io
    >>> buf = io.BytesIO()
    >>> with h5py.File(buf, "w") as f:
    ...     f["A"] = np.eye(2)
    ...     f["c"] = np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])
    >>> with h5py.File(buf, "r") as f:
    ...     check_hdf5(f, path="r.h5", key="RESULT", max_bytes=100, names=["A"])
    ...     check_hdf5(f, path="r.h5", key="RESULT", max_bytes=100)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: RESULT: variable 'c' in r.h5 has a compound type; only numbers and strings are read
    """
    import h5py

    wanted = None if names is None else set(names)
    found, total = [], 0

    def refuse(msg):
        raise ConfigError(msg, key=key)

    def links(name, link):
        if isinstance(link, h5py.ExternalLink):
            refuse(f"'/{name}' in {path} is an external link to {link.filename!r}; "
                   "data from other files is not read")

    if hasattr(f, "visititems_links"):
        f.visititems_links(links)

    datasets = []
    f.visititems(lambda name, obj: datasets.append((name, obj))
                 if isinstance(obj, h5py.Dataset) else None)
    for name, ds in datasets:
        found.append(name)
        if wanted is not None and name not in wanted:
            continue
        where = f"variable {name!r} in {path}"
        dcpl = ds.id.get_create_plist()
        if dcpl.get_external_count() > 0:
            refuse(f"{where} keeps its data in an external file; data from other files is "
                   "not read")
        if dcpl.get_layout() == h5py.h5d.VIRTUAL:
            refuse(f"{where} is a virtual dataset (data mapped from other files); not read")
        if ds.shape is None:
            refuse(f"{where} has a null dataspace (no data)")
        kind = _type_problem(ds.dtype, matlab_complex)
        if kind:
            refuse(f"{where} has {kind}; only numbers and strings are read")
        nbytes = math.prod(ds.shape) * ds.dtype.itemsize
        if nbytes > max_bytes:
            refuse(f"{where} declares shape {ds.shape} ({nbytes:.3g} bytes), more than the "
                   f"{max_bytes:.3g} bytes read per variable")
        total += nbytes
        if max_total is not None and total > max_total:
            refuse(f"the datasets of {path} declare more than {max_total:.3g} bytes in all "
                   f"(at '/{name}')")
    return found


def _type_problem(dt, matlab_complex: bool) -> str:
    import h5py

    if h5py.check_string_dtype(dt) is not None:
        return ""
    if h5py.check_ref_dtype(dt) is not None:
        return "an object-reference type"
    if dt.names is not None:
        if matlab_complex and {"real", "imag"} <= set(dt.names):
            return ""
        return "a compound type"
    if h5py.check_vlen_dtype(dt) is not None:
        return "a variable-length type"
    if dt.subdtype is not None:
        return "an array type"
    if dt.kind in "biufc":
        return ""
    if dt.kind == "S":
        return ""
    if dt.kind == "O":
        return "an object type"
    return f"a {np.dtype(dt).name} type" if dt.kind != "V" else "an opaque type"
