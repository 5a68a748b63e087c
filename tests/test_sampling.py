"""Scene-file geometry sampling in the Rust core (sample_polyline, sample_polygon): the
NumPy implementation it replaced, kept here as the oracle, gives the same points bit for bit;
the bindings' arguments, results and errors."""

from __future__ import annotations

import numpy as np
import pytest

from sloshy import scenes
from sloshy._core import sample_polygon, sample_polyline

# --------------------------------------------------------------------------- the oracle
# The NumPy implementation that scenes.py used before the port, unchanged.


def _old_polyline(points: np.ndarray, spacing: float, layers: int) -> np.ndarray:
    out = []
    for a, b in zip(points[:-1], points[1:], strict=True):
        d = b - a
        length = float(np.hypot(*d))
        if length == 0:
            continue
        t = d / length
        normal = np.array([-t[1], t[0]])
        k = max(1, round(length / spacing))
        s = (np.arange(k) + 0.5) / k
        base = a + np.outer(s, d)
        for layer in range(layers):
            out.append(base + normal * (layer + 0.5) * spacing)
    pts = np.vstack(out) if out else np.zeros((0, 2))
    keep: list[np.ndarray] = []
    for p in pts:
        if not keep or np.min(np.hypot(*(np.array(keep) - p).T)) > 0.5 * spacing:
            keep.append(p)
    return np.array(keep).reshape(-1, 2)


def _old_inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), bool)
    for (x1, y1), (x2, y2) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        crosses = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < xc)
    return inside


def _old_edge_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    d = np.full(len(points), np.inf)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-300), 0, 1)
        d = np.minimum(d, np.hypot(*(points - (a + np.outer(t, ab))).T))
    return d


def _old_polygon(poly: np.ndarray, spacing: float, layers: int | None) -> np.ndarray:
    lo = np.floor(poly.min(axis=0) / spacing) * spacing
    hi = np.ceil(poly.max(axis=0) / spacing) * spacing
    xs = np.arange(lo[0], hi[0], spacing) + 0.5 * spacing
    ys = np.arange(lo[1], hi[1], spacing) + 0.5 * spacing
    cand = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    keep = _old_inside(cand, poly)
    if layers is not None:
        keep &= _old_edge_distance(cand, poly) <= layers * spacing
    return cand[keep]


def _bitwise(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype == np.float64 and a.shape == b.shape and a.tobytes() == b.tobytes()


# --------------------------------------------------------------------------- inputs

_RNG = np.random.default_rng(20240601)
_SPACINGS = [0.5, 0.1, 0.37, 1 / 3, 0.25]


def _polylines() -> list[tuple[np.ndarray, float, int]]:
    out = []
    for i in range(12):
        pts = _RNG.uniform(-4, 4, (int(_RNG.integers(2, 7)), 2))
        if i % 3 == 0:
            pts = np.round(pts)  # corners on the lattice: exact joints
        if i % 4 == 1:
            pts = np.vstack([pts, pts[::-1]])  # back along itself
        if i % 5 == 2:
            pts = np.insert(pts, 1, pts[1], axis=0)  # a zero-length segment
        out.append((pts, _SPACINGS[i % len(_SPACINGS)], 1 + i % 3))
    # a closed square, and segments of 2.5 and 3.5 spacings (round half to even)
    out.append((np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]], float), 0.5, 3))
    out.append((np.array([[0.0, 0.0], [1.25, 0.0], [1.25, 1.75]]), 0.5, 2))
    return out


def _polygons() -> list[tuple[np.ndarray, float]]:
    out = []
    for i in range(8):  # convex, either orientation
        a = np.sort(_RNG.uniform(0, 2 * np.pi, int(_RNG.integers(3, 8))))
        poly = _RNG.uniform(0.5, 4) * np.stack([np.cos(a), np.sin(a)], 1) + _RNG.uniform(-2, 2, 2)
        out.append((poly[::-1] if i % 2 else poly, _SPACINGS[i % len(_SPACINGS)]))
    for i in range(6):  # stars (concave)
        n = int(_RNG.integers(3, 7))
        a = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False) + _RNG.uniform(0, 1)
        r = np.where(np.arange(2 * n) % 2 == 0, _RNG.uniform(2, 4), _RNG.uniform(0.5, 1.9))
        out.append((r[:, None] * np.stack([np.cos(a), np.sin(a)], 1), _SPACINGS[i % 5]))
    u = np.array([[0, 0], [6, 0], [6, 5], [4, 5], [4, 2], [2, 2], [2, 5], [0, 5]], float)
    out += [(u, 0.5), (u + 0.3, 1 / 3), (np.vstack([u, u[:1]]), 0.25)]  # last: closed twice
    out.append((np.array([[0.1, 0.1], [0.45, 0.1], [0.3, 0.45]]), 0.5))  # one candidate
    return out


# --------------------------------------------------------------------------- tests


def test_polyline_is_the_numpy_implementation_bit_for_bit():
    for pts, dx, layers in _polylines():
        assert _bitwise(sample_polyline(pts, dx, layers), _old_polyline(pts, dx, layers))


@pytest.mark.parametrize("layers", [None, 1, 2, 3])
def test_polygon_is_the_numpy_implementation_bit_for_bit(layers):
    for poly, dx in _polygons():
        assert _bitwise(sample_polygon(poly, dx, layers), _old_polygon(poly, dx, layers))


def test_scene_file_geometry_is_unchanged():
    # the wedge and baffle of the built-in obstacle scene
    wedge = np.array([[24, 1], [32, 1], [32, 7]], float)
    for layers in (None, 1, 2):
        assert _bitwise(sample_polygon(wedge, 0.5, layers), _old_polygon(wedge, 0.5, layers))
    baffle = np.array([[20, 23], [20, 11]], float)
    assert _bitwise(sample_polyline(baffle, 0.5, 2), _old_polyline(baffle, 0.5, 2))
    assert scenes.sample_polygon is sample_polygon and scenes.sample_polyline is sample_polyline


def test_hollow_polygon_keeps_the_fused_dot_products_at_ties():
    # The NumPy version's dot products went through OpenBLAS, whose x86-64 kernels fuse the
    # last multiply-add; for this 3-4-5 triangle one lattice point lies at the wall thickness
    # to the last bit, and unfused arithmetic would keep it (2294 points). The core fuses
    # on every platform.
    tri = np.array([[0.05, -0.95], [9.05, -0.95], [9.05, 11.05]])
    assert len(sample_polygon(tri, 0.1, 7)) == 2293


def test_arguments_and_results():
    # array-likes of ints or floats; (M, 2) float64 results, (0, 2) when empty
    w = sample_polyline([[0, 0], [2, 0]], 0.5, 1)
    assert w.dtype == np.float64 and w.shape == (4, 2)
    np.testing.assert_array_equal(w, [[0.25, 0.25], [0.75, 0.25], [1.25, 0.25], [1.75, 0.25]])
    assert sample_polyline([[1, 1], [1, 1]], 0.5, 1).shape == (0, 2)
    square = ((0, 0), (2, 0), (2, 2), (0, 2))
    assert sample_polygon(square, 0.5).shape == (16, 2)
    assert sample_polygon(square, 0.5, layers=None).shape == (16, 2)
    assert sample_polygon(square, 0.5, layers=1).shape == (12, 2)
    assert sample_polygon([[0, 1], [3, 1], [1, 1]], 0.5).shape == (0, 2)


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: sample_polyline([[0, 0]], 0.5, 1), ValueError, "points"),
        (lambda: sample_polyline([[0, 0], [np.nan, 0]], 0.5, 1), ValueError, "points"),
        (lambda: sample_polyline([[0, 0], [1, 0]], 0.0, 1), ValueError, "spacing"),
        (lambda: sample_polyline([[0, 0], [1, 0]], 0.5, 0), ValueError, "layers"),
        (lambda: sample_polyline([[0, 0], [1, 0]], 0.5, 1.5), TypeError, "layers"),
        (lambda: sample_polyline([[0, 0], [1e7, 0]], 1e-3, 100), ValueError, "points"),
        (lambda: sample_polyline([0, 1, 2], 0.5, 1), ValueError, "points"),
        (lambda: sample_polygon([[0, 0], [1, 0]], 0.5), ValueError, "points"),
        (lambda: sample_polygon([[0, 0], [1, 0], [0, np.inf]], 0.5), ValueError, "points"),
        (lambda: sample_polygon([[0, 0], [1, 0], [0, 1]], -1.0), ValueError, "spacing"),
        (lambda: sample_polygon([[0, 0], [1, 0], [0, 1]], 0.5, 0), ValueError, "layers"),
        (lambda: sample_polygon([[0, 0], [1e5, 0], [0, 1e5]], 1e-3), ValueError, "points"),
        (lambda: sample_polygon([["a", "b"]] * 3, 0.5), TypeError, "points"),
    ],
)
def test_bad_arguments_name_themselves(call, error, name):
    with pytest.raises(error, match=f"^{name}: "):
        call()


def test_scene_file_errors_name_the_points_line(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[world]\nh = 0.5\n\n[[polygon]]\npoints = [[0, 0], [4, 0], [nan, 3]]\n")
    with pytest.raises(scenes.SceneError, match=r"s\.toml:5: polygon\[0\]\.points: point 2"):
        scenes.load(p)
