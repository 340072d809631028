"""Point-cloud files: PCD (ascii, binary, binary_compressed), PLY (ascii, binary little/big endian), NPY.

Each reader returns a :class:`Cloud`: the valid (N,3) float32 points (finite, not at the origin), for an
organised cloud (a PCD with HEIGHT above 1, an (H, W, 3) .npy) the pixel each came from, and, where
the file has a per-point time field (:data:`rptrack.io.frames.TIME_FIELDS`), its raw values for those
points; the folder reader turns them into absolute times once it knows the file's stamp. Decoding is vectorised
(structured dtypes); the one byte loop is the LZF decompressor of ``binary_compressed`` PCDs.
"""

from __future__ import annotations

import io
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rptrack.io.frames import TIME_FIELDS, PixelGrid, RecordingError, SkipFrame, organised
from rptrack.io.pointcloud2 import valid_points

CLOUD_SUFFIXES = (".pcd", ".ply", ".npy")


@dataclass(eq=False)
class Cloud:
    """Finite points of a file, the raw values of its time field (None without one) and, for an organised
    cloud, the pixel each point came from (None for an unorganised one)."""

    points: np.ndarray
    time_values: np.ndarray | None = None
    time_field: str | None = None
    grid: PixelGrid | None = None


def read_cloud(path: str | Path) -> Cloud:
    """Reads a .pcd, .ply or .npy file; :class:`RecordingError` (``"{path}: ..."``) when it cannot."""
    path = Path(path)
    suffix = path.suffix.lower()
    readers = {".pcd": read_pcd, ".ply": read_ply, ".npy": read_npy}
    if suffix not in readers:
        raise RecordingError(f"{path}: not a point-cloud file (expected {', '.join(CLOUD_SUFFIXES)})")
    return readers[suffix](path)


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, not a point-cloud file") from None
    except OSError as err:
        raise RecordingError(f"{path}: cannot be read ({err.strerror or err})") from None


def _finish(path: Path, columns: dict[str, np.ndarray], n: int, shape: tuple[int, int] = (1, 0)) -> Cloud:
    """Cloud from x, y, z (and time) columns: non-finite rows dropped, empty clouds refused. ``shape``:
    (height, width) of an organised cloud of ``n`` = height x width points, in row-major order."""
    if n == 0:
        raise SkipFrame(f"{path}: the cloud has no points")
    pts = np.empty((n, 3), np.float32)
    pts[:, 0] = columns["x"]
    pts[:, 1] = columns["y"]
    pts[:, 2] = columns["z"]
    try:
        pts, keep = valid_points(pts)
    except SkipFrame as err:
        raise SkipFrame(f"{path}: {err}") from None
    time_field = next((t for t in TIME_FIELDS if t in columns), None)
    times = None
    if time_field is not None:
        times = np.asarray(columns[time_field]).reshape(-1)
        times = times if keep is None else times[keep]
    height, width = shape
    grid = organised(height, width, keep) if height * width == n else None
    return Cloud(pts, times, time_field, grid)


# --------------------------------------------------------------------------------------------- LZF


def lzf_decompress(data: bytes, size: int) -> bytes:
    """LZF (liblzf, as PCL's binary_compressed uses it) decompression of ``data`` into ``size`` bytes.

    Raises ValueError on corrupt or truncated input. No maintained package with wheels provides raw LZF
    (python-lzf is source-only), so this is a plain loop over the LZF tokens: literal runs and
    back-references are slice copies, overlapping references repeat their period.
    """
    src = bytes(data)
    n = len(src)
    out = bytearray(size)
    ip = op = 0
    try:
        while ip < n:
            ctrl = src[ip]
            ip += 1
            if ctrl < 32:  # literal run of ctrl + 1 bytes
                end = op + ctrl + 1
                if end > size or ip + ctrl + 1 > n:
                    raise ValueError("literal run past the end")
                out[op:end] = src[ip:ip + ctrl + 1]
                ip += ctrl + 1
                op = end
                continue
            length = ctrl >> 5  # back-reference
            if length == 7:
                length += src[ip]
                ip += 1
            ref = op - ((ctrl & 0x1F) << 8) - src[ip] - 1
            ip += 1
            length += 2
            end = op + length
            if ref < 0 or end > size:
                raise ValueError("back-reference out of range")
            dist = op - ref
            if dist >= length:
                out[op:end] = out[ref:ref + length]
            else:
                out[op:end] = (out[ref:op] * (length // dist + 1))[:length]
            op = end
    except IndexError:
        raise ValueError("compressed data ends inside a token") from None
    if op != size:
        raise ValueError(f"decompressed to {op} bytes, the header says {size}")
    return bytes(out)


# --------------------------------------------------------------------------------------------- PCD

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8",
              ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def read_pcd(path: str | Path) -> Cloud:
    """A PCD file (v0.5-0.7): DATA ascii, binary or binary_compressed; any fields, sizes and counts."""
    path = Path(path)
    raw = _read_bytes(path)
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0 or pos > 64 * 1024:
            raise RecordingError(f"{path}: not a PCD file (no DATA line in the header)")
        line = raw[pos:end].decode("ascii", "replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key.upper()] = values
        if key.upper() == "DATA":
            break
    try:
        names = header["FIELDS"]
        sizes = [int(s) for s in header["SIZE"]]
        types = [t.upper() for t in header["TYPE"]]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(names))]
        width = int(header["WIDTH"][0])
        height = int(header.get("HEIGHT", ["1"])[0])
        npoints = int(header.get("POINTS", [str(width * height)])[0])
        kind = header["DATA"][0].lower()
    except KeyError as err:
        raise RecordingError(f"{path}: not a PCD file (header has no {err.args[0]} line)") from None
    except (ValueError, IndexError):
        raise RecordingError(f"{path}: malformed PCD header") from None
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise RecordingError(f"{path}: PCD header has {len(names)} FIELDS but {len(sizes)} SIZE, "
                             f"{len(types)} TYPE and {len(counts)} COUNT entries")
    missing = [c for c in "xyz" if c not in names]
    if missing:
        raise RecordingError(f"{path}: the cloud has no {'/'.join(missing)} field (fields: {' '.join(names)})")
    formats = []
    for name, size, typ, count in zip(names, sizes, types, counts, strict=True):
        code = _PCD_TYPES.get((typ, size))
        if code is None:
            raise RecordingError(f"{path}: field {name!r} has unsupported TYPE {typ} SIZE {size}")
        formats.append(np.dtype("<" + code) if count == 1 else np.dtype(("<" + code, (count,))))
    used = [n for n in ("x", "y", "z", *TIME_FIELDS) if n in names]
    body = memoryview(raw)[pos:]
    if kind == "ascii":
        columns = _pcd_ascii(path, body, names, formats, counts, npoints, used)
    elif kind == "binary":
        columns = _pcd_binary(path, body, names, formats, npoints, used)
    elif kind == "binary_compressed":
        columns = _pcd_compressed(path, body, names, formats, npoints, used)
    else:
        raise RecordingError(f"{path}: unknown PCD DATA kind {kind!r}")
    return _finish(path, columns, npoints, (height, width))


def _unique(names: list[str]) -> list[str]:
    """Field names numpy accepts: padding fields ``_`` (and other repeats) get distinct names."""
    out, seen = [], set()
    for i, n in enumerate(names):
        out.append(n if n not in seen else f"{n}__{i}")
        seen.add(n)
    return out


def _pcd_binary(path, body, names, formats, npoints, used):
    dt = np.dtype({"names": _unique(names), "formats": formats})
    need = dt.itemsize * npoints
    if len(body) < need:
        raise RecordingError(f"{path}: truncated binary PCD: {len(body)} bytes of data, "
                             f"{npoints} points x {dt.itemsize} bytes = {need} expected")
    arr = np.frombuffer(body, dtype=dt, count=npoints)
    return {n: arr[n] for n in used}


def _pcd_compressed(path, body, names, formats, npoints, used):
    if len(body) < 8:
        raise RecordingError(f"{path}: truncated binary_compressed PCD (no size header)")
    csize, usize = struct.unpack("<II", body[:8])
    itemsize = sum(f.itemsize for f in formats)
    if usize != itemsize * npoints:
        raise RecordingError(f"{path}: binary_compressed PCD unpacks to {usize} bytes, but "
                             f"{npoints} points x {itemsize} bytes = {itemsize * npoints}")
    if len(body) < 8 + csize:
        raise RecordingError(f"{path}: truncated binary_compressed PCD: {len(body) - 8} of {csize} bytes")
    if npoints == 0:
        return {n: np.empty(0) for n in used}
    try:
        data = lzf_decompress(body[8:8 + csize], usize)
    except ValueError as err:
        raise RecordingError(f"{path}: corrupt binary_compressed PCD ({err})") from None
    columns, offset = {}, 0
    for name, fmt in zip(names, formats, strict=True):  # field after field (structure of arrays)
        if name in used and name not in columns:
            columns[name] = np.frombuffer(data, dtype=fmt, count=npoints, offset=offset)
        offset += fmt.itemsize * npoints
    return columns


def _pcd_ascii(path, body, names, formats, counts, npoints, used):
    ncols = sum(counts)
    text = bytes(body).decode("ascii", "replace")
    try:
        with warnings.catch_warnings():  # an empty body is reported below, not as numpy's warning
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2, comments="#")
    except ValueError as err:
        raise RecordingError(f"{path}: malformed ascii PCD data ({str(err).splitlines()[0]})") from None
    if table.size == 0:
        table = table.reshape(0, ncols)
    if table.shape[1] != ncols or table.shape[0] < npoints:
        raise RecordingError(f"{path}: ascii PCD has {table.shape[0]} rows of {table.shape[1]} values, "
                             f"expected {npoints} rows of {ncols}")
    columns, col = {}, 0
    for name, count in zip(names, counts, strict=True):
        if name in used and name not in columns and count == 1:
            columns[name] = table[:npoints, col]
        col += count
    return columns


# --------------------------------------------------------------------------------------------- PLY

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path: str | Path) -> Cloud:
    """The ``vertex`` element of a PLY file (ascii, binary_little_endian, binary_big_endian).

    Other elements (faces, ...) are skipped; before the vertices only elements without list properties can
    be skipped in binary files.
    """
    path = Path(path)
    raw = _read_bytes(path)
    if not raw.startswith(b"ply"):
        raise RecordingError(f"{path}: not a PLY file (no 'ply' magic)")
    end = raw.find(b"end_header")
    if end < 0:
        raise RecordingError(f"{path}: not a PLY file (no end_header)")
    body_start = raw.find(b"\n", end) + 1
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str | None]]]] = []  # name, count, [(prop, type|None=list)]
    for line in raw[:end].decode("ascii", "replace").splitlines()[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        try:
            if parts[0] == "format":
                fmt = parts[1]
            elif parts[0] == "element":
                elements.append((parts[1], int(parts[2]), []))
            elif parts[0] == "property":
                if not elements:
                    raise ValueError
                if parts[1] == "list":
                    elements[-1][2].append((parts[4], None))
                else:
                    elements[-1][2].append((parts[2], parts[1]))
        except (IndexError, ValueError):
            raise RecordingError(f"{path}: malformed PLY header line {line!r}") from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise RecordingError(f"{path}: unsupported PLY format {fmt!r}")
    vi = next((i for i, e in enumerate(elements) if e[0] == "vertex"), None)
    if vi is None:
        raise RecordingError(f"{path}: PLY file has no vertex element")
    _, nvert, props = elements[vi]
    prop_names = [p[0] for p in props]
    missing = [c for c in "xyz" if c not in prop_names]
    if missing:
        raise RecordingError(f"{path}: the cloud has no {'/'.join(missing)} field (vertex properties: "
                             f"{' '.join(prop_names)})")
    if any(t is None for _, t in props):
        raise RecordingError(f"{path}: PLY vertex element has list properties")
    for name, typ in props:
        if typ not in _PLY_TYPES:
            raise RecordingError(f"{path}: PLY property {name!r} has unknown type {typ!r}")
    used = [n for n in ("x", "y", "z", *TIME_FIELDS) if n in prop_names]
    body = memoryview(raw)[body_start:]
    if fmt == "ascii":
        lines = bytes(body).decode("ascii", "replace").splitlines()
        skip = sum(e[1] for e in elements[:vi])
        rows = lines[skip:skip + nvert]
        if len(rows) < nvert:
            raise RecordingError(f"{path}: truncated PLY: {len(rows)} of {nvert} vertices")
        try:
            table = np.loadtxt(rows, dtype=np.float64, ndmin=2) if rows else np.empty((0, len(props)))
        except ValueError as err:
            raise RecordingError(f"{path}: malformed ascii PLY data ({str(err).splitlines()[0]})") from None
        if table.shape[1] < len(props):
            raise RecordingError(f"{path}: PLY vertex rows have {table.shape[1]} values, expected {len(props)}")
        columns = {n: table[:, prop_names.index(n)] for n in used}
        return _finish(path, columns, nvert)
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = 0
    for name, count, eprops in elements[:vi]:
        if any(t is None for _, t in eprops):
            raise RecordingError(f"{path}: cannot skip PLY element {name!r} (list properties) before the vertices")
        offset += count * sum(np.dtype(_PLY_TYPES.get(t, "u1")).itemsize for _, t in eprops)
    dt = np.dtype({"names": _unique(prop_names), "formats": [order + _PLY_TYPES[t] for _, t in props]})
    if len(body) < offset + dt.itemsize * nvert:
        raise RecordingError(f"{path}: truncated PLY: {len(body) - offset} bytes for {nvert} vertices of "
                             f"{dt.itemsize} bytes")
    arr = np.frombuffer(body, dtype=dt, count=nvert, offset=offset)
    return _finish(path, {n: arr[n] for n in used}, nvert)


# --------------------------------------------------------------------------------------------- NPY


def read_npy(path: str | Path) -> Cloud:
    """An .npy array: (N,3+) numbers (columns x, y, z, the rest ignored) or a structured array with x, y, z
    fields (and optionally a time field); an (H,W,3+) array or an (H,W) structured one is an organised
    cloud (an image of points, NaN where there was no return)."""
    path = Path(path)
    if not path.is_file():
        _read_bytes(path)  # raises the right message
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
    except Exception as err:  # noqa: BLE001 - numpy raises ValueError, OSError, EOFError, tokenize errors...
        text = (str(err).strip() or type(err).__name__).splitlines()[0]
        raise RecordingError(f"{path}: not a NumPy .npy array ({text})") from None
    if arr.dtype.names:
        missing = [c for c in "xyz" if c not in arr.dtype.names]
        if missing:
            raise RecordingError(f"{path}: the array has no {'/'.join(missing)} field "
                                 f"(fields: {' '.join(arr.dtype.names)})")
        flat = arr.reshape(-1)
        columns = {n: flat[n] for n in ("x", "y", "z", *TIME_FIELDS) if n in arr.dtype.names}
        return _finish(path, columns, flat.shape[0], arr.shape if arr.ndim == 2 else (1, 0))
    if arr.ndim not in (2, 3) or arr.shape[-1] < 3 or arr.dtype.kind not in "iuf":
        raise RecordingError(f"{path}: expected an (N,3+) array of numbers (or an organised (H,W,3+) one), got "
                             f"shape {arr.shape} {arr.dtype}")
    shape = arr.shape[:2] if arr.ndim == 3 else (1, 0)
    flat = arr.reshape(-1, arr.shape[-1])
    return _finish(path, {"x": flat[:, 0], "y": flat[:, 1], "z": flat[:, 2]}, flat.shape[0], shape)

