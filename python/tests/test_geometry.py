"""Tessellation, the inside test and the radial distance, against closed forms,
trimesh and the CLI's export."""

import numpy as np
import pytest

import prim
from conftest import cli_json

trimesh = pytest.importorskip("trimesh", reason="trimesh is part of the test extra (pip install ./python[test])")


def rotation(rx, ry, rz):
    """R = Rz(rz)·Ry(ry)·Rx(rx) (spec §6)."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    rx_ = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry_ = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz_ = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz_ @ ry_ @ rx_


def one(kind, size, eps, t=(0.3, -0.2, 0.5), r=(0.4, -0.3, 1.2)):
    return prim.Model.from_arrays([kind], [size], [eps], [t], [r])


def local(points, t, r):
    rot = rotation(*np.asarray(r, dtype=np.float32).astype(np.float64))
    return (points - np.asarray(t, dtype=np.float32).astype(np.float64)) @ rot


def test_inside_matches_closed_forms():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2.5, 2.5, size=(20000, 3))
    a = np.array([1.5, 0.7, 1.1], dtype=np.float32).astype(np.float64)
    t, r = (0.3, -0.2, 0.5), (0.4, -0.3, 1.2)
    q = local(pts, t, r) / a
    # ε1 = ε2 = 1: the ellipsoid (superellipsoid, code 5).
    ball = one(5, a, (1.0, 1.0), t, r)
    expected = (q**2).sum(axis=1) < 1.0
    got = ball.inside(pts)
    assert got.dtype == np.bool_ and got.shape == (len(pts),)
    # Points within 1e-9 of the surface may fall either way in floating point.
    near = np.abs((q**2).sum(axis=1) - 1.0) < 1e-9
    assert np.array_equal(got[~near], expected[~near])
    assert expected.sum() > 500
    # The cuboid (code 1) is the box |x| < a, |y| < b, |z| < c.
    box = one(1, a, (0.1, 0.1), t, r)
    expected = (np.abs(q) < 1.0).all(axis=1)
    near = np.abs(np.abs(q) - 1.0).min(axis=1) < 1e-9
    assert np.array_equal(box.inside(pts)[~near], expected[~near])


def test_sphere_sdf_is_the_euclidean_distance():
    ball = one(5, (0.75, 0.75, 0.75), (1.0, 1.0), (0.25, 0.0, -0.5), (0.0, 0.0, 0.0))
    pts = np.random.default_rng(2).normal(size=(5000, 3))
    d = ball.sdf(pts)
    exact = np.linalg.norm(pts - [0.25, 0.0, -0.5], axis=1) - 0.75
    assert np.allclose(d, exact, atol=1e-6)
    assert np.array_equal(d < 0, ball.inside(pts))
    empty = prim.Model.from_arrays(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 3)), np.zeros((0, 3)))
    assert np.isinf(empty.sdf(pts[:3])).all() and not empty.inside(pts[:3]).any()


def test_sdf_sign_is_the_inside_test_of_the_union(corpus):
    model = prim.read(corpus / "valid" / "all-types.prim")
    lo, hi = model.bounding_box()
    pts = np.random.default_rng(3).uniform(lo, hi, size=(20000, 3))
    inside = model.inside(pts)
    assert 0 < inside.sum() < len(pts)
    assert np.array_equal(model.sdf(pts) < 0, inside)


def test_inside_of_a_difference_agrees_with_the_rust_tests(corpus):
    # The points of tests/subtract.rs::s7_5_1_semantics on the same bowl (spec §7.5.1).
    bowl = prim.read(corpus / "valid" / "subtract-bowl.prim")
    pts = np.array([[0.0, 0.0, -0.95], [0.0, 0.0, -0.5], [0.95, 0.0, 0.1], [0.0, 0.0, -0.875]])
    assert bowl.inside(pts).tolist() == [True, False, False, False]
    d = bowl.sdf(pts)
    assert d[0] < 0 and d[1] > 0 and d[2] > 0 and abs(d[3]) < 1e-9
    # Its volume, as tests/subtract.rs::cli_export_solid measures it: 2/3 π (1 − 0.875³).
    exact = 2.0 / 3.0 * np.pi * (1.0 - 0.875**3)
    n = 400_000
    share = bowl.inside(np.random.default_rng(5).uniform(-1.0, 1.0, size=(n, 3))).mean()
    sigma = np.sqrt(share * (1 - share) / n) * 8.0
    assert abs(share * 8.0 - exact) < 4 * sigma, (share * 8.0, exact)
    # Every primitive positive, the cavity is inside again.
    arr = bowl.primitives
    union = prim.Model.from_arrays(arr, negative=np.zeros(len(arr), dtype=bool))
    assert union.inside(pts[1:2]).tolist() == [True]
    assert np.array_equal(union.sdf(pts) < 0, union.inside(pts))


def test_every_type_monte_carlo_volume_matches_its_mesh(corpus):
    model = prim.read(corpus / "valid" / "all-types.prim")
    arr = model.primitives
    rng = np.random.default_rng(4)
    for i in range(len(arr)):
        single = prim.Model.from_arrays(arr[i : i + 1])
        mesh = single.to_trimesh()
        assert mesh.is_watertight, prim.TYPE_NAMES[arr["type"][i]]
        lo, hi = mesh.bounds
        n = 200_000
        pts = rng.uniform(lo, hi, size=(n, 3))
        share = single.inside(pts).mean()
        mc = share * np.prod(hi - lo)
        sigma = np.sqrt(share * (1 - share) / n) * np.prod(hi - lo)
        # The mesh's volume is within 1 % of the closed form (tests/tess.rs).
        assert abs(mc - mesh.volume) < 4 * sigma + 0.015 * mesh.volume, prim.TYPE_NAMES[arr["type"][i]]


def test_tessellate_matches_the_cli_export(corpus, tmp_path):
    model = prim.read(corpus / "valid" / "all-types.prim")
    v, f, ids = model.tessellate()
    assert v.dtype == np.float32 and v.shape[1] == 3
    assert f.dtype == np.uint32 and f.shape[1] == 3 and f.max() < len(v)
    assert ids.dtype == np.uint32 and len(ids) == len(f)
    assert np.array_equal(np.unique(ids), np.arange(len(model)))
    report = cli_json("export", corpus / "valid" / "all-types.prim", "-o", tmp_path / "out.obj")
    assert report["triangles"] == len(f)
    assert report["vertices"] == len(v)
    per = [p["triangles"] for p in report["per_primitive"]]
    assert per == np.bincount(ids, minlength=len(model)).tolist()
    vm, fm, idm = model.tessellate(merge=True)
    assert len(fm) == len(f) and np.array_equal(idm, ids) and len(vm) < len(v)


def test_cuboid_is_twelve_triangles_on_eight_corners():
    box = one(1, (1.0, 2.0, 3.0), (0.1, 0.1))
    v, f, ids = box.tessellate(merge=True)
    assert len(f) == 12 and len(v) == 8 and (ids == 0).all()
    mesh = box.to_trimesh()
    assert mesh.is_watertight and abs(mesh.volume - 48.0) < 1e-4
    assert (mesh.face_attributes["primitive_id"] == 0).all()


def test_tessellate_rejects_bad_options():
    box = one(1, (1.0, 2.0, 3.0), (0.1, 0.1))
    with pytest.raises(prim.ParameterError):
        box.tessellate(segments=2)
    with pytest.raises(prim.ParameterError):
        box.tessellate(tolerance=-1.0)
    with pytest.raises(prim.ParameterError):
        box.inside(np.zeros((4, 2)))
