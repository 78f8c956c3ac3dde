"""Damaged results files fail fast and corrupted data is never trusted (issue 14, items 3 and 4).

Why a damaged file could hang: a file left by a killed SWMR writer still has its "open for
writing" flags set, so it can only be opened in SWMR read mode, and an SWMR reader retries every
metadata block whose checksum fails (HDF5's default: 100 attempts with exponentially growing
sleeps), since for a live writer a bad checksum may be a block caught mid-write.  For a truncated
or damaged file every attempt fails the same way: the reader sleeps for hours at 0% CPU.

The fix here, used by every reader (`open_results`):
  * the superblock is read first: no HDF5 signature, or a file shorter than the end-of-file
    address the superblock records (truncated), is refused at once;
  * the file is opened without SWMR when that works (then HDF5 never retries);
  * only a file whose writer left it flagged open is opened in SWMR mode, with the metadata read
    attempts set to 1 (H5Pset_metadata_read_attempts) when no live run holds its lock, so a bad
    block fails on its first read; while a live writer holds the lock a few attempts are kept,
    which is what they exist for.

Checksums: every dataset that a writer appends to is chunked with HDF5's Fletcher32 filter (a
read of a damaged chunk fails); the checkpoint slot and the status group carry a SHA-256 digest
(`digest_arrays`), checked before a restart (`ResultsIntegrityError` names the dataset).
"""
import ctypes
import glob
import hashlib
import os
import struct

import h5py
import numpy as np

from .lock import LockHeldError, ResultsLock, is_locked

SIGNATURE = b"\x89HDF\r\n\x1a\n"
LIVE_WRITER_ATTEMPTS = 12


class ResultsFileError(ValueError):
    """A results file cannot be read: missing, not HDF5, truncated or damaged."""


class ResultsIntegrityError(ResultsFileError):
    """Data in a results file fails its checksum or digest (`dataset` names it)."""

    def __init__(self, path, dataset, why):
        self.dataset = dataset
        super().__init__(f"results file {path} is damaged: {dataset} {why}; refusing to use it "
                         "(rerun with --overwrite to start over)")


def _superblock_eof(head):
    """(offset of the signature, stored end-of-file address relative to it, base address) from
    the first bytes of a file, or None when no HDF5 signature is found."""
    for off in (0, 512, 1024, 2048, 4096, 8192):
        if head[off:off + 8] != SIGNATURE:
            continue
        b = head[off:]
        version = b[8]
        if version in (2, 3):
            so = b[9]
            fmt = {4: "<I", 8: "<Q"}.get(so)
            if fmt is None:
                return None
            base = struct.unpack_from(fmt, b, 12)[0]
            eof = struct.unpack_from(fmt, b, 12 + 2 * so)[0]
            return off, eof, base
        if version in (0, 1):
            so = b[13]
            fmt = {4: "<I", 8: "<Q"}.get(so)
            if fmt is None:
                return None
            start = 24 if version == 0 else 28
            base = struct.unpack_from(fmt, b, start)[0]
            eof = struct.unpack_from(fmt, b, start + 2 * so)[0]
            return off, eof, base
        return None
    return None


def check_file(path):
    """Refuse, in microseconds and without HDF5, a results file that is missing, empty, not HDF5
    or shorter than its superblock says (truncated).  Raises FileNotFoundError/ResultsFileError."""
    path = os.fspath(path)
    try:
        size = os.stat(path).st_size
        with open(path, "rb") as f:
            head = f.read(8192 + 64)
    except FileNotFoundError:
        raise FileNotFoundError(f"results file {path} does not exist") from None
    except OSError as exc:
        raise ResultsFileError(f"results file {path}: cannot read ({exc.strerror})") from None
    sb = _superblock_eof(head)
    if sb is None:
        raise ResultsFileError(f"results file {path} is not an HDF5 file (or its superblock is damaged; "
                               f"{size} bytes)")
    off, eof, base = sb
    if size < base + eof:
        raise ResultsFileError(f"results file {path} is damaged: truncated to {size} of {base + eof} bytes "
                               "(a copy or disk that stopped early?)")


def _hdf5_library():
    """ctypes handle of the HDF5 library h5py is linked against (None if not found)."""
    here = os.path.dirname(h5py.__file__)
    for pattern in (os.path.join(here, "..", "h5py.libs", "libhdf5-*.so*"),
                    os.path.join(here, ".dylibs", "libhdf5*.dylib")):
        for cand in sorted(glob.glob(pattern)):
            if "_hl" in os.path.basename(cand):
                continue
            try:
                lib = ctypes.CDLL(cand)
                lib.H5Pset_metadata_read_attempts.argtypes = [ctypes.c_int64, ctypes.c_uint]
                return lib
            except (OSError, AttributeError):
                continue
    try:                                    # h5py built against a system HDF5
        lib = ctypes.CDLL("libhdf5.so")
        lib.H5Pset_metadata_read_attempts.argtypes = [ctypes.c_int64, ctypes.c_uint]
        return lib
    except (OSError, AttributeError):
        return None


_LIB = []


def _lib():
    if not _LIB:
        _LIB.append(_hdf5_library())
    return _LIB[0]


def _swmr_open(path, attempts):
    """Open `path` in SWMR read mode with at most `attempts` reads of a metadata block."""
    lib = _lib()
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
    if lib is not None:
        lib.H5Pset_metadata_read_attempts(fapl.id, attempts)
    fid = h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDONLY | h5py.h5f.ACC_SWMR_READ, fapl=fapl)
    return h5py.File(fid)


def open_results(path):
    """Open a results file for reading without ever hanging (module docstring); raises
    FileNotFoundError or ResultsFileError with a one-line reason."""
    path = os.fspath(path)
    check_file(path)
    try:
        return h5py.File(path, "r")
    except OSError as first:
        text = str(first)
        if "truncated" in text:
            raise ResultsFileError(f"results file {path} is damaged: {text}") from None
    attempts = LIVE_WRITER_ATTEMPTS if is_locked(path) else 1
    try:
        return _swmr_open(path, attempts)
    except OSError as exc:
        raise ResultsFileError(f"results file {path} is damaged or unreadable: {exc}") from None


def opens_plainly(path):
    """True when `h5py.File(path, "r")` opens the file (no writer left it flagged open)."""
    try:
        h5py.File(os.fspath(path), "r").close()
    except OSError:
        return False
    return True


def clear_open_flags(path):
    """Clear the "open for writing" flags that a killed run's writer left in the superblock of
    results file `path` (what HDF5's h5clear does), so that any HDF5 reader opens it, plain
    `h5py.File(path, "r")` and ParaView included.  Only for a file no live run writes: the
    results lock is taken for the moment it takes (a live holder: nothing is done).  Callers
    verify the file first (Results.verify); gelshell export, figures and info do.  Returns True
    when flags were cleared, False when there were none, a live run holds the file, or this
    HDF5 build cannot clear them (the file still opens through open_results)."""
    path = os.fspath(path)
    if opens_plainly(path):
        return False
    lib = _lib()
    if lib is None or not hasattr(lib, "H5Pset"):
        return False
    try:
        with ResultsLock(path, warn=lambda msg: None):
            fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
            lib.H5Pset.argtypes = [ctypes.c_int64, ctypes.c_char_p, ctypes.c_void_p]
            flag = ctypes.c_uint32(1)     # hbool_t "true", whether it is 1 or 4 bytes (little-endian)
            if lib.H5Pset(fapl.id, b"clear_status_flags", ctypes.byref(flag)) < 0:
                return False
            h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDWR, fapl=fapl).close()
    except (LockHeldError, OSError):
        return False
    return opens_plainly(path)


def digest_arrays(*arrays):
    """SHA-256 hex digest of arrays (dtype, shape and bytes, in order): the checkpoint slot's and
    the status group's digests."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def read_all(f, path, rows=None):
    """Read every dataset of an open results file (each Fletcher32 chunk is checked on read);
    raises ResultsIntegrityError naming the first dataset that fails.  `rows` (dataset name ->
    index) reads only that row of a dataset: a checkpoint slot's datasets in the slot in use,
    since a run killed while writing the other slot may have left that one torn."""
    bad = []
    rows = rows or {}      # None: every dataset whole

    def visit(name, obj):
        """Read one dataset (or its row of `rows`), noting the first that fails."""
        if isinstance(obj, h5py.Dataset) and not bad:
            try:
                obj[rows[name]] if name in rows else obj[()]
            except OSError as exc:
                bad.append((name, str(exc)))

    f.visititems(visit)
    if bad:
        name, why = bad[0]
        raise ResultsIntegrityError(path, name, f"fails its checksum ({why.splitlines()[0]})")
