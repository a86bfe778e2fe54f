"""pnlk.data: readers on the real files, resampling, normalisation, synthetic shapes, ModelNet40
(Princeton ModelNet; Wu et al., CVPR 2015) and the Stanford Bunny scans (Stanford 3D Scanning
Repository) with their bun.conf poses.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from pnlk import InputError
from pnlk.data import (
    SHAPES, ModelNet40, Normalization, SyntheticShapes, bunny_ground_truth, class_half,
    normalize_unit_cube, read_bun_conf, read_cloud, read_mesh, resample, sample_surface,
    shape_names, synthetic_shape,
)
from pnlk.geometry import invert, transform_points

pytestmark = pytest.mark.data


@pytest.fixture(scope="module")
def bunny(data_dir):
    d = data_dir / "bunny" / "data"
    return {"dir": d, "bun000": read_cloud(d / "bun000.ply"), "bun045": read_cloud(d / "bun045.ply")}


def _write_ply(path, fmt, verts, extra=True, faces=None):
    """A PLY like the bunny range scans: vertex x y z, a range_grid list element, faces."""
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    rows = len(verts) + 3
    head = ["ply", f"format {fmt} 1.0", "comment written by test_data",
            f"element vertex {len(verts)}", "property float x", "property float y", "property float z"]
    if faces is not None:
        head += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    if extra:
        head += [f"element range_grid {rows}", "property list uchar int vertex_indices"]
    head.append("end_header")
    body = bytearray(("\n".join(head) + "\n").encode())
    grid = [[]] * 3 + [[i] for i in range(len(verts))]
    if order is None:
        body += "".join(f"{x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in verts).encode()
        if faces is not None:
            body += "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in faces).encode()
        if extra:
            body += "".join(f"{len(g)}" + "".join(f" {i}" for i in g) + "\n" for g in grid).encode()
    else:
        body += np.asarray(verts, dtype=order + "f4").tobytes()
        for group in ([faces] if faces is not None else []) + ([grid] if extra else []):
            for f in group:
                body += np.uint8(len(f)).tobytes() + np.asarray(f, dtype=order + "i4").tobytes()
    path.write_bytes(bytes(body))
    return path


# ---------------------------------------------------------------------------------- readers


def test_bunny_range_scans_ascii_ply(bunny):
    a, b = bunny["bun000"], bunny["bun045"]
    assert a.shape == (40256, 3) and b.shape == (40097, 3)
    # metres: the bunny is about 15 cm across
    assert 0.1 < (a.max(0) - a.min(0)).max() < 0.2
    # the first vertex line of bun045.ply after end_header
    np.testing.assert_array_equal(b[0], np.float64([-0.0075, 0.0342091, 0.0703997]))


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_ply_formats_read_the_same_points(bunny, fmt, tmp_path):
    pts = bunny["bun045"][:5000].astype(np.float32)
    path = _write_ply(tmp_path / "scan.ply", fmt, pts)
    got = read_cloud(path)
    assert got.dtype == np.float64
    # binary stores the float32 values; ascii their 9-digit decimals, which round back exactly
    np.testing.assert_array_equal(got.astype(np.float32), pts)
    if fmt != "ascii":
        np.testing.assert_array_equal(got, pts.astype(np.float64))


def test_ply_faces_and_mesh_sampling(data_dir, tmp_path):
    mesh = read_mesh(data_dir / "bunny" / "reconstruction" / "bun_zipper.ply")
    assert mesh.vertices.shape == (35947, 3) and mesh.faces.shape == (69451, 3)
    quads = _write_ply(tmp_path / "quad.ply", "binary_little_endian",
                       [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], faces=[[0, 1, 2, 3]])
    m = read_mesh(quads)
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3]]   # the quad, split in two triangles
    pts = sample_surface(mesh.vertices, mesh.faces, 2000, seed=0)
    assert pts.shape == (2000, 3)
    lo, hi = mesh.vertices.min(0), mesh.vertices.max(0)
    assert np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12)


def test_off_files_including_modelnet_header_bug(data_dir):
    off = data_dir / "modelnet40" / "off"
    first = (off / "bathtub" / "train" / "bathtub_0001.off").read_text().splitlines()[0]
    assert first == "OFF3514 3546 0"   # the known ModelNet header bug is really in the file
    tub = read_mesh(off / "bathtub" / "train" / "bathtub_0001.off")
    assert tub.vertices.shape == (3514, 3)
    np.testing.assert_allclose(tub.vertices[0], [18.5143, -29.8765, -23.0382])
    assert tub.faces.shape[0] >= 3546 and tub.faces.max() < 3514
    plane = read_cloud(off / "airplane" / "train" / "airplane_0003.off")
    assert plane.shape == (42472, 3)


def test_normal_resampled_txt_and_npy(data_dir, tmp_path):
    txt = data_dir / "modelnet40" / "normal_resampled" / "chair" / "train" / "chair_0391.txt"
    pts = read_cloud(txt)
    assert pts.shape == (10000, 3)
    # in the unit sphere (up to the file's 4-digit rounding); the normals are dropped
    assert 0.99 < np.linalg.norm(pts, axis=1).max() <= 1.001
    first = [float(v) for v in txt.read_text().splitlines()[0].split(",")[:3]]
    np.testing.assert_array_equal(pts[0], first)
    np.save(tmp_path / "c.npy", pts)
    np.testing.assert_array_equal(read_cloud(tmp_path / "c.npy"), pts)


def test_corrupted_files_give_clear_errors(bunny, tmp_path):
    src = (bunny["dir"] / "bun045.ply").read_bytes()
    cases = {
        "no_end.ply": src.replace(b"end_header", b"end_headr"),
        "magic.ply": b"plx" + src[3:],
        "format.ply": src.replace(b"format ascii 1.0", b"format utf16 1.0"),
        "element.ply": src.replace(b"element vertex 40097", b"element vertex many"),
        "noz.ply": src.replace(b"property float z", b"property float w"),
        "short.ply": src[:src.index(b"end_header") + 11 + 2000],
        "text.ply": src.replace(b"-0.0075 0.0342091", b"-0.0075 0.03x2091", 1),
        "nan.ply": src.replace(b"-0.0075 0.0342091", b"-0.0075 nan", 1),
    }
    expect = {
        "no_end.ply": "no 'end_header'", "magic.ply": "not a PLY file",
        "format.ply": "corrupted PLY header", "element.ply": "corrupted PLY header",
        "noz.ply": "no 'z' property", "short.ply": "ends early", "text.ply": "not a number",
        "nan.ply": "non-finite",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(InputError, match=expect[name]):
            read_cloud(tmp_path / name)
    off = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    bad_off = {
        "magic.off": (b"FFO" + off[3:], "not an OFF file"),
        "counts.off": (off.replace(b"3 1 0", b"3 x 0"), "corrupted OFF header"),
        "short.off": (off.replace(b"3 1 0", b"30 1 0"), "ends early"),
    }
    for name, (data, msg) in bad_off.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(InputError, match=msg):
            read_cloud(tmp_path / name)
    (tmp_path / "cloud.xyzw").write_text("0 0 0\n")
    with pytest.raises(InputError, match="unknown cloud format"):
        read_cloud(tmp_path / "cloud.xyzw")
    with pytest.raises(InputError, match="not found"):
        read_cloud(tmp_path / "missing.ply")
    (tmp_path / "ok.off").write_bytes(off)
    assert read_mesh(tmp_path / "ok.off").faces.tolist() == [[0, 1, 2]]


# ------------------------------------------------------------------- resampling, normalising


def test_resample_down_and_up(bunny):
    pts = bunny["bun000"][:1000]
    down = resample(pts, 256, seed=1)
    assert down.shape == (256, 3) and len(np.unique(down, axis=0)) == 256
    up = resample(pts, 1500, seed=1)
    assert up.shape == (1500, 3)
    assert len(np.unique(up, axis=0)) == len(np.unique(pts, axis=0))   # every input point kept
    np.testing.assert_array_equal(resample(pts, 256, seed=1), down)
    assert not np.array_equal(resample(pts, 256, seed=2), down)
    with pytest.raises(InputError, match="positive integer"):
        resample(pts, 0)


def test_unit_cube_normalisation_and_mapping_back(bunny, rng):
    tmpl, src = bunny["bun000"], bunny["bun045"]
    norm = Normalization.unit_cube(tmpl)
    t = norm.apply(tmpl)
    assert (t.max(0) - t.min(0)).max() == pytest.approx(1.0)
    np.testing.assert_allclose(t.mean(0), 0.0, atol=1e-12)
    np.testing.assert_allclose(norm.unapply(t), tmpl, atol=1e-15)
    np.testing.assert_allclose(normalize_unit_cube(tmpl), t)
    # a transform between the normalised clouds maps back to the same motion in metres
    T = bunny_ground_truth()
    T_n = norm.transform_to_normalized(T)
    np.testing.assert_allclose(transform_points(T_n, norm.apply(src)),
                               norm.apply(transform_points(T, src)), atol=1e-12)
    np.testing.assert_allclose(norm.transform_to_original(T_n), T, atol=1e-15)


def test_surface_sampling_is_area_weighted():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 1], [0, 3, 1.0]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])   # areas 0.5 and 3.0
    pts = sample_surface(verts, faces, 20000, seed=0)
    on_top = pts[:, 2] == 1.0
    assert abs(on_top.mean() - 3.0 / 3.5) < 0.01
    bottom = pts[~on_top]
    assert np.all(bottom[:, 0] + bottom[:, 1] <= 1.0 + 1e-12) and np.all(bottom >= -1e-12)


def test_synthetic_shapes(rng):
    for kind in SHAPES:
        a = synthetic_shape(kind, 500, seed=3)
        assert a.shape == (500, 3)
        assert (a.max(0) - a.min(0)).max() == pytest.approx(1.0)
        np.testing.assert_array_equal(a, synthetic_shape(kind, 500, seed=3))
        assert not np.allclose(a, synthetic_shape(kind, 500, seed=4))
    s = synthetic_shape("sphere", 400, seed=5, normalize=False)
    r = np.linalg.norm(s, axis=1)
    assert r.std() < 1e-12 and 0.3 <= r.mean() <= 0.6
    ds = SyntheticShapes(12, num_points=64, seed=1)
    labels = [ds[i][1] for i in range(len(ds))]
    assert sorted(set(labels)) == list(range(len(SHAPES)))
    np.testing.assert_array_equal(ds[7][0], SyntheticShapes(12, num_points=64, seed=1)[7][0])
    with pytest.raises(InputError, match="unknown synthetic shape"):
        synthetic_shape("cube")


# ------------------------------------------------------------------------------- ModelNet40


def test_modelnet40_off_layout_and_halves(data_dir):
    names = shape_names()
    h1, h2 = class_half(1), class_half("half2")
    assert len(names) == 40 and len(h1) == len(h2) == 20
    assert not set(h1) & set(h2) and set(h1) | set(h2) == set(names)
    ds = ModelNet40(split="train", num_points=1024)
    assert ds.layout == "off" and len(ds) == 8
    s = ds[1]
    assert s.class_name == "bathtub" and s.label == names.index("bathtub")
    assert s.points.shape == (1024, 3)
    assert (s.points.max(0) - s.points.min(0)).max() <= 1.0 + 1e-12
    np.testing.assert_array_equal(ModelNet40(num_points=1024)[1].points, s.points)
    half = ModelNet40(classes="half2", num_points=256)
    assert {f[1] for f in half.files} == {"monitor", "stool"}   # the half-2 classes present
    surf = ModelNet40(num_points=512, surface=True)[1]
    assert surf.points.shape == (512, 3)
    with pytest.raises(InputError, match="split"):
        ModelNet40(split="val")


def test_modelnet40_normal_resampled_layouts(data_dir, tmp_path):
    nr = data_dir / "modelnet40" / "normal_resampled"
    ds = ModelNet40(root=nr, num_points=2048)
    assert ds.layout == "normal_resampled" and len(ds) == 32
    # the official release: <root>/<class>/<name>.txt listed in modelnet40_{train,test}.txt
    root = tmp_path / "modelnet40_normal_resampled"
    for c in ("chair", "cup"):
        (root / c).mkdir(parents=True)
        f = next((nr / c / "train").glob("*.txt"))
        shutil.copy(f, root / c / f.name)
        (root / "modelnet40_test.txt").open("a").write(f.stem + "\n")
    off = ModelNet40(root=root, split="test", num_points=100)
    assert off.layout == "normal_resampled" and sorted(s[1] for s in off.files) == ["chair", "cup"]
    assert off[0].points.shape == (100, 3)


# -------------------------------------------------------------------------------- the bunny


def test_bun_conf_pose_convention(bunny):
    """bun.conf maps a scan point p to the common frame as R^T p + t (not R p + t)."""
    cKDTree = pytest.importorskip("scipy.spatial", reason="the check uses a kd-tree").cKDTree
    poses = read_bun_conf(bunny["dir"] / "bun.conf")
    np.testing.assert_allclose(poses["bun000.ply"], np.eye(4))
    tree = cKDTree(bunny["bun000"])
    T = bunny_ground_truth("bun045.ply", "bun000.ply")
    aligned = np.median(tree.query(transform_points(T, bunny["bun045"]))[0])
    before = np.median(tree.query(bunny["bun045"])[0])
    wrong = T.copy()
    wrong[:3, :3] = T[:3, :3].T   # R p + t
    wrong_d = np.median(tree.query(transform_points(wrong, bunny["bun045"]))[0])
    print(f"\nbun045 -> bun000 median NN distance: {before * 1e3:.2f} mm before, "
          f"{aligned * 1e3:.3f} mm with R^T p + t, {wrong_d * 1e3:.2f} mm with R p + t")
    assert aligned < 0.0005 and before > 0.02 and wrong_d > 0.02
    # ground truth between two scans composes through the common frame
    T90 = bunny_ground_truth("bun090.ply", "bun045.ply")
    np.testing.assert_allclose(T90, invert(poses["bun045.ply"]) @ poses["bun090.ply"])
