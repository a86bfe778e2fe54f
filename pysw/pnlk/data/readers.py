"""Readers for point-cloud and mesh files: PLY (ascii, binary), OFF, ModelNet ``.txt`` and ``.npy``.

Every reader returns float64 arrays and raises :class:`pnlk.errors.InputError` with the file name
for anything it cannot read: a missing file, a corrupted header, data that ends early, values that
are not numbers, NaN coordinates or an unknown extension. numpy only.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cloud import as_cloud
from ..errors import InputError

#: Extensions :func:`read_cloud` understands (lower case).
CLOUD_FORMATS = (".ply", ".off", ".txt", ".npy")
#: Extensions :func:`read_mesh` understands.
MESH_FORMATS = (".ply", ".off")

_MAX_HEADER = 1 << 16  # a PLY header longer than this has lost its end_header

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


@dataclass
class Mesh:
    """A triangle mesh: ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64 vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


def _check_file(path: str | os.PathLike) -> Path:
    p = Path(path)
    if not p.exists():
        raise InputError(f"file not found: {p}")
    if not p.is_file():
        raise InputError(f"{p}: not a regular file")
    return p


def _suffix(p: Path, allowed: tuple[str, ...], what: str) -> str:
    suf = p.suffix.lower()
    if suf not in allowed:
        shown = f"'{p.suffix}'" if p.suffix else "no extension"
        raise InputError(f"{p.name}: unknown {what} format ({shown}); pnlk reads {', '.join(allowed)}")
    return suf


def read_cloud(path: str | os.PathLike) -> np.ndarray:
    """The points of a cloud or mesh file as (N, 3) float64 (mesh vertices alone, no sampling).

    ``.ply`` (vertex x, y, z), ``.off`` (vertices), ``.txt`` (one point per line,
    ``x,y,z[,nx,ny,nz...]`` comma- or space-separated, as in ModelNet40 ``normal_resampled``) and
    ``.npy`` ((N, 3) array).
    """
    p = _check_file(path)
    suf = _suffix(p, CLOUD_FORMATS, "cloud")
    if suf == ".ply":
        pts = _read_ply(p, want_faces=False)[0]
    elif suf == ".off":
        pts = _read_off(p, want_faces=False)[0]
    elif suf == ".txt":
        pts = _read_txt(p)
    else:
        pts = _read_npy(p)
    return as_cloud(pts, name=p.name)


def read_mesh(path: str | os.PathLike) -> Mesh:
    """A ``.ply`` or ``.off`` mesh; polygons are split into triangles (fan triangulation)."""
    p = _check_file(path)
    suf = _suffix(p, MESH_FORMATS, "mesh")
    verts, faces = (_read_ply if suf == ".ply" else _read_off)(p, want_faces=True)
    verts = as_cloud(verts, name=p.name)
    if faces is None or len(faces) == 0:
        raise InputError(f"{p.name}: has no faces, so its surface cannot be sampled")
    return Mesh(verts, _triangulate(faces, verts.shape[0], p.name))


def _triangulate(faces: list[np.ndarray] | np.ndarray, num_vertices: int, name: str) -> np.ndarray:
    if isinstance(faces, np.ndarray):  # already (F, k) with one k
        polys = [faces]
    else:
        by_len: dict[int, list[np.ndarray]] = {}
        for f in faces:
            by_len.setdefault(len(f), []).append(f)
        polys = [np.stack(v) for v in by_len.values()]
    tris = []
    for P in polys:
        k = P.shape[1]
        if k < 3:
            continue  # points and edges have no area
        for j in range(1, k - 1):
            tris.append(np.stack([P[:, 0], P[:, j], P[:, j + 1]], axis=1))
    if not tris:
        raise InputError(f"{name}: no face has three or more vertices")
    out = np.concatenate(tris).astype(np.int64)
    if out.min() < 0 or out.max() >= num_vertices:
        raise InputError(f"{name}: a face refers to a vertex index outside 0..{num_vertices - 1}")
    return out


# --------------------------------------------------------------------------------------------
# PLY


@dataclass
class _PlyProp:
    name: str
    dtype: str            # numpy type code of the value (or of the list items)
    count_dtype: str | None = None   # for list properties


@dataclass
class _PlyElement:
    name: str
    count: int
    props: list[_PlyProp]

    @property
    def has_lists(self) -> bool:
        return any(p.count_dtype for p in self.props)


def _ply_header(data: bytes, name: str) -> tuple[str | None, list[_PlyElement], int]:
    if not data.startswith(b"ply"):
        raise InputError(f"{name}: not a PLY file (it does not start with 'ply')")
    m = re.search(rb"end_header[ \t]*\r?\n", data[:_MAX_HEADER])
    if m is None:
        raise InputError(f"{name}: corrupted PLY header (no 'end_header' line)")
    try:
        lines = data[:m.start()].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{name}: corrupted PLY header (not ASCII text)") from None
    fmt = None
    have_fmt = False
    elements: list[_PlyElement] = []
    for i, raw in enumerate(lines[1:], start=2):
        tok = raw.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        where = f"{name}: corrupted PLY header, line {i} ('{raw.strip()}')"
        if tok[0] == "format":
            if len(tok) != 3 or tok[1] not in _PLY_FORMATS:
                raise InputError(f"{where}: expected 'format ascii|binary_little_endian|"
                                 "binary_big_endian 1.0'")
            fmt, have_fmt = _PLY_FORMATS[tok[1]], True
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise InputError(f"{where}: expected 'element NAME COUNT'")
            elements.append(_PlyElement(tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise InputError(f"{where}: a property before any element")
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES:
                    raise InputError(f"{where}: unknown property type")
                if _PLY_TYPES[tok[2]][0] == "f":
                    raise InputError(f"{where}: a list count must be an integer type")
                elements[-1].props.append(_PlyProp(tok[4], _PLY_TYPES[tok[3]], _PLY_TYPES[tok[2]]))
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                elements[-1].props.append(_PlyProp(tok[2], _PLY_TYPES[tok[1]]))
            else:
                raise InputError(f"{where}: expected 'property TYPE NAME' or "
                                 "'property list COUNT_TYPE ITEM_TYPE NAME'")
        else:
            raise InputError(f"{where}: unknown keyword '{tok[0]}'")
    if not have_fmt:
        raise InputError(f"{name}: corrupted PLY header (no 'format' line)")
    return fmt, elements, m.end()


def _read_ply(p: Path, want_faces: bool):
    data = p.read_bytes()
    name = p.name
    fmt, elements, offset = _ply_header(data, name)
    names = [e.name for e in elements]
    if "vertex" not in names:
        raise InputError(f"{name}: the PLY header declares no 'vertex' element")
    vertex = elements[names.index("vertex")]
    pnames = [q.name for q in vertex.props]
    for axis in "xyz":
        if axis not in pnames:
            raise InputError(f"{name}: the PLY vertex element has no '{axis}' property")
        if vertex.props[pnames.index(axis)].count_dtype:
            raise InputError(f"{name}: the PLY vertex property '{axis}' is a list")
    face_el = None
    if want_faces:
        for e in elements:
            if e.name == "face" and any(q.name in ("vertex_indices", "vertex_index") and q.count_dtype
                                        for q in e.props):
                face_el = e
    needed = max(names.index("vertex"), elements.index(face_el) if face_el else -1)
    reader = _ply_ascii_elements if fmt is None else _ply_binary_elements
    parsed = reader(data, offset, elements[:needed + 1], fmt, name)
    v = parsed["vertex"]
    verts = np.stack([np.asarray(v[a], dtype=np.float64) for a in "xyz"], axis=1)
    faces = None
    if face_el is not None:
        f = parsed["face"]
        faces = f.get("vertex_indices", f.get("vertex_index"))
    return verts, faces


def _ply_ascii_elements(data: bytes, offset: int, elements: list[_PlyElement], fmt, name: str):
    lines = data[offset:].split(b"\n")
    out: dict[str, dict] = {}
    pos = 0
    for e in elements:
        block = lines[pos:pos + e.count]
        if len(block) < e.count or (e.count and not block[-1].strip()):
            have = sum(1 for b in block if b.strip())
            raise InputError(f"{name}: the file ends early: element '{e.name}' declares "
                             f"{e.count} rows but the data holds {have}")
        pos += e.count
        if not e.has_lists:
            try:
                vals = np.array(b" ".join(block).split(), dtype=np.float64)
            except ValueError:
                raise InputError(f"{name}: element '{e.name}' holds a value that is not a number") from None
            if vals.size != e.count * len(e.props):
                raise InputError(f"{name}: element '{e.name}' rows do not have "
                                 f"{len(e.props)} values each")
            vals = vals.reshape(e.count, len(e.props))
            out[e.name] = {q.name: vals[:, j] for j, q in enumerate(e.props)}
        elif e.name == "face":
            out[e.name] = _ply_ascii_lists(block, e, name)
        # other list elements (e.g. the bunny scans' range_grid) are skipped line by line
    return out


def _ply_ascii_lists(block: list[bytes], e: _PlyElement, name: str) -> dict:
    cols: dict[str, list] = {q.name: [] for q in e.props}
    for row in block:
        try:
            tok = [int(float(t)) for t in row.split()]
        except ValueError:
            raise InputError(f"{name}: element '{e.name}' holds a value that is not a number") from None
        k = 0
        for q in e.props:
            if k >= len(tok):
                raise InputError(f"{name}: a row of element '{e.name}' is too short")
            if q.count_dtype:
                n = tok[k]
                if n < 0 or k + 1 + n > len(tok):
                    raise InputError(f"{name}: a row of element '{e.name}' is too short")
                cols[q.name].append(np.asarray(tok[k + 1:k + 1 + n], dtype=np.int64))
                k += 1 + n
            else:
                cols[q.name].append(tok[k])
                k += 1
    return cols


def _ply_binary_elements(data: bytes, offset: int, elements: list[_PlyElement], fmt: str, name: str):
    out: dict[str, dict] = {}
    buf = memoryview(data)
    pos = offset
    for e in elements:
        if not e.has_lists:
            dt = np.dtype([(q.name, fmt + q.dtype) for q in e.props])
            need = dt.itemsize * e.count
            if pos + need > len(data):
                raise InputError(f"{name}: the file ends early: element '{e.name}' declares "
                                 f"{e.count} rows but the data holds {(len(data) - pos) // dt.itemsize}")
            arr = np.frombuffer(buf, dtype=dt, count=e.count, offset=pos)
            out[e.name] = {q.name: arr[q.name] for q in e.props}
            pos += need
        else:
            out[e.name], pos = _ply_binary_lists(buf, pos, e, fmt, name)
    return out


def _ply_binary_lists(buf: memoryview, pos: int, e: _PlyElement, fmt: str, name: str):
    cols: dict[str, list] = {q.name: [] for q in e.props}
    end = len(buf)

    def take(dtype: str, n: int):
        nonlocal pos
        dt = np.dtype(fmt + dtype)
        if pos + dt.itemsize * n > end:
            raise InputError(f"{name}: the file ends early inside element '{e.name}'")
        a = np.frombuffer(buf, dtype=dt, count=n, offset=pos)
        pos += dt.itemsize * n
        return a

    # Fast path: one list property whose rows all have the first row's length (triangles).
    if len(e.props) == 1 and e.count > 0:
        q = e.props[0]
        n0 = int(take(q.count_dtype, 1)[0])
        pos -= np.dtype(q.count_dtype).itemsize
        row = np.dtype([("n", fmt + q.count_dtype), ("v", fmt + q.dtype, (n0,))])
        if pos + row.itemsize * e.count <= end:
            arr = np.frombuffer(buf, dtype=row, count=e.count, offset=pos)
            if np.all(arr["n"] == n0):
                pos += row.itemsize * e.count
                return {q.name: arr["v"].astype(np.int64).reshape(e.count, n0)}, pos
    for _ in range(e.count):
        for q in e.props:
            if q.count_dtype:
                n = int(take(q.count_dtype, 1)[0])
                cols[q.name].append(take(q.dtype, n).astype(np.int64))
            else:
                cols[q.name].append(take(q.dtype, 1)[0])
    return cols, pos


# --------------------------------------------------------------------------------------------
# OFF


def _read_off(p: Path, want_faces: bool):
    name = p.name
    try:
        text = p.read_text(encoding="ascii", errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"{name}: not an OFF file (not ASCII text)") from None
    lines = []
    for raw in text.splitlines():
        s = raw.split("#", 1)[0].strip()
        if s:
            lines.append(s)
    if not lines or not lines[0].startswith("OFF"):
        first = lines[0][:40] if lines else ""
        raise InputError(f"{name}: not an OFF file (the first line '{first}' does not start with 'OFF')")
    # ModelNet40 has files whose first line glues the counts to the keyword: "OFF3514 3546 0".
    rest = lines[0][3:].strip()
    body = 1
    if not rest:
        if len(lines) < 2:
            raise InputError(f"{name}: corrupted OFF header (no vertex/face counts)")
        rest, body = lines[1], 2
    counts = rest.split()
    if len(counts) < 2 or not all(c.isdigit() for c in counts[:3]):
        raise InputError(f"{name}: corrupted OFF header: expected 'NUM_VERTICES NUM_FACES NUM_EDGES', "
                         f"got '{rest[:40]}'")
    nv, nf = int(counts[0]), int(counts[1])
    vlines = lines[body:body + nv]
    if len(vlines) < nv:
        raise InputError(f"{name}: the file ends early: the header declares {nv} vertices, "
                         f"the data holds {len(vlines)}")
    try:
        vals = np.array(" ".join(vlines).split(), dtype=np.float64)
        if vals.size == 3 * nv:
            verts = vals.reshape(nv, 3)
        else:  # per-vertex extras (colours): keep the first three numbers of each line
            toks = [ln.split() for ln in vlines]
            short = [i for i, t in enumerate(toks) if len(t) < 3]
            if short:
                raise InputError(f"{name}: vertex {short[0]} has fewer than 3 coordinates")
            verts = np.array([[float(t) for t in tk[:3]] for tk in toks], dtype=np.float64)
    except InputError:
        raise
    except ValueError:
        raise InputError(f"{name}: a vertex line holds a value that is not a number") from None
    verts = verts.reshape(nv, 3)
    faces = None
    if want_faces:
        flines = lines[body + nv:body + nv + nf]
        if len(flines) < nf:
            raise InputError(f"{name}: the file ends early: the header declares {nf} faces, "
                             f"the data holds {len(flines)}")
        faces = []
        for ln in flines:
            tok = ln.split()
            try:
                k = int(tok[0])
                idx = np.array([int(t) for t in tok[1:1 + k]], dtype=np.int64)
            except (ValueError, IndexError):
                raise InputError(f"{name}: a face line is not 'K i1 ... iK': '{ln[:40]}'") from None
            if idx.size != k:
                raise InputError(f"{name}: a face line lists fewer than its {k} vertices")
            faces.append(idx)
    return verts, faces


# --------------------------------------------------------------------------------------------
# text and npy


def _read_txt(p: Path) -> np.ndarray:
    name = p.name
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{name}: not a text file") from None
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise InputError(f"{name}: the cloud is empty (no point lines)")
    sep = "," if "," in rows[0] else None
    try:
        table = [[float(t) for t in (r.split(sep) if sep else r.split())] for r in rows]
    except ValueError:
        raise InputError(f"{name}: a line holds a value that is not a number") from None
    ncol = {len(r) for r in table}
    if len(ncol) != 1:
        raise InputError(f"{name}: lines have different numbers of values {sorted(ncol)}")
    a = np.asarray(table, dtype=np.float64)
    if a.shape[1] < 3:
        raise InputError(f"{name}: expected at least x, y, z per line, got {a.shape[1]} value(s)")
    return a[:, :3]


def _read_npy(p: Path) -> np.ndarray:
    try:
        a = np.load(p, allow_pickle=False)
    except Exception as e:  # ValueError, OSError, EOFError ...
        raise InputError(f"{p.name}: not a readable .npy file ({type(e).__name__}: {e})") from None
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "iuf":
        raise InputError(f"{p.name}: expected a numeric (N, 3) array")
    return a
