"""Field probes: SphWorld.sample (Shepard-normalised kernel interpolants over the fluid), the
[[probe]] entries of scene files and the probes.csv that `sloshy run` writes."""

from __future__ import annotations

import csv
import math
import tomllib

import numpy as np
import pytest

import sloshy
from conftest import assert_same_state, snapshot
from sloshy import scenes
from sloshy.cli import main

FIELDS = ("pressure", "velocity", "density")


def cubic_spline(r: np.ndarray, h: float) -> np.ndarray:
    """The 2D cubic spline W(r, h) of DESIGN.md section 1 (sigma = 10 / (7 pi h^2))."""
    q = r / h
    w = np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, 0.25 * np.clip(2.0 - q, 0.0, None) ** 3)
    return 10.0 / (7.0 * math.pi * h * h) * w


def brute_force(w: sloshy.SphWorld, points: np.ndarray, period_x: float | None = None):
    """The interpolants of pressure, velocity and density at `points`, by the definition:
    f(x) = sum_j V_j f_j W(x - x_j) / sum_j V_j W(x - x_j), V_j = m / rho_j, over every fluid
    particle strictly within the support radius (x distances to the nearest image when
    `period_x` is given); NaN where there is none."""
    d = points[:, None, :] - w.positions[None, :, :]
    if period_x is not None:
        d[..., 0] -= period_x * np.round(d[..., 0] / period_x)
    r = np.hypot(d[..., 0], d[..., 1])
    inside = r < w.support_radius
    weight = np.where(inside, w.mass / w.densities * cubic_spline(r, w.h), 0.0)
    den = weight.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {
            "pressure": weight @ w.pressures / den,
            "velocity": (weight @ w.velocities) / den[:, None],
            "density": weight @ w.densities / den,
        }
    for v in out.values():
        v[~inside.any(axis=1)] = np.nan
    return out


def lattice_world(
    lower=(0.0, 0.0), size=(12.0, 12.0), velocity=None, **kw
) -> tuple[sloshy.SphWorld, np.ndarray]:
    """A block of fluid on the lattice of spacing 0.5 (h = 0.5), no gravity, no walls, at
    rest on its lattice (no step taken), velocities `velocity(x)`."""
    kw.setdefault("gravity", (0.0, 0.0))
    kw.setdefault("sound_speed", 10.0)
    w = sloshy.SphWorld(**kw)
    x = sloshy.sample_lattice(lower, size, w.spacing)
    w.add_fluid(x, None if velocity is None else velocity(x))
    return w, x


# --------------------------------------------------------------------------- analytic


def test_a_constant_field_is_reproduced_to_round_off():
    # Shepard normalisation: sum_j w_j c / sum_j w_j = c for any weights, so a constant
    # velocity comes back wherever a particle is within reach, the block's edges and corners
    # included (the points reach 0.65 beyond the outer particles, each side). Round-off: each
    # sum of about 13 products carries at most 13 eps relative error, so
    # |error| <= 2 * 13 * 1.1e-16 |c| < 1e-14 |c|.
    c = np.array([0.3, -1.7])
    w, _ = lattice_world(velocity=lambda x: np.tile(c, (len(x), 1)))
    rng = np.random.default_rng(1)
    pts = np.vstack([rng.uniform(-0.4, 12.4, (300, 2)), [[0, 0], [12, 12], [6, 12.5]]])
    got = w.sample(pts, "velocity")["velocity"]
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, np.tile(c, (len(pts), 1)), rtol=1e-14, atol=0)


def _linear(a, b):
    return lambda x: a + x @ b.T


A, B = np.array([0.7, -0.2]), np.array([[0.3, -1.1], [0.45, 0.8]])


def test_a_linear_field_is_exact_at_lattice_symmetric_points():
    # For u = a + B x, the Shepard interpolant is a + B xbar with xbar = sum_j w_j x_j / sum w_j:
    # the error is B (xbar - x). Deep inside a lattice at rest (the point at least two support
    # radii from the block's edges, so every neighbour has a full lattice around it and the
    # same density, hence the same V_j), the weights are mirror-symmetric about lattice points
    # and about cell centres, so xbar = x exactly and only round-off remains: the sums' relative
    # round-off (13 terms, < 3e-15) times |u| <= |a| + |B| |x|, and the densities' round-off
    # (about 1e-15 relative) moving xbar by that times the support (1.0).
    w, _ = lattice_world(velocity=_linear(A, B))
    k = np.arange(5, 20) * 0.5  # 2.5 ... 9.5: the corners of the lattice's cells
    centres = np.stack(np.meshgrid(k, k), -1).reshape(-1, 2)
    got = w.sample(centres, "velocity")["velocity"]
    want = _linear(A, B)(centres)
    scale = np.abs(A).max() + np.abs(B).sum(1).max() * 10.0
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * scale)
    # and lattice points ((k + 1/2) dx): the same symmetry
    lattice_points = np.stack(np.meshgrid(k + 0.25, k + 0.25), -1).reshape(-1, 2)
    got = w.sample(lattice_points, "velocity")["velocity"]
    np.testing.assert_allclose(got, _linear(A, B)(lattice_points), rtol=0, atol=1e-13 * scale)


def _first_moment_bound(h: float, dx: float) -> float:
    """max over positions x of |g(x)|, g = xbar - x (each component), for the cubic spline on
    the infinite square lattice of spacing dx with equal volumes, from the kernel's definition
    (not from sloshy). g is periodic with period dx and odd about the lattice's mirror lines
    (spacing dx / 2), so its maximum over the plane is its maximum over the quarter cell
    [0, dx/2]^2, where it is sampled on a 101 x 101 grid (spacing dx / 200). The maximum is a
    critical point of the smooth g (also on a mirror line, where g is even across it), so a
    sample at distance d <= dx / 283 from it misses it by at most |g''| d^2 / 2; g varies on
    the scale of its zero spacing, |g''| <~ (2 pi / dx)^2 max|g|, so the miss is < 2.5e-4 of
    the maximum, which the factor 1.01 covers."""
    reach = math.ceil(2 * h / dx) + 1
    k = (np.arange(-reach, reach + 1) + 0.5) * dx
    lat = np.stack(np.meshgrid(k, k), -1).reshape(-1, 2)
    s = np.linspace(0.0, 0.5 * dx, 101)
    x = np.stack(np.meshgrid(s, s), -1).reshape(-1, 2)
    d = lat[None, :, :] - x[:, None, :]
    wgt = cubic_spline(np.hypot(d[..., 0], d[..., 1]), h)
    offset = (wgt[..., None] * d).sum(1) / wgt.sum(1)[:, None]
    return 1.01 * float(np.abs(offset).max())


def test_a_linear_field_is_within_the_lattice_first_moment_at_any_interior_point():
    # The error is B (xbar - x); with equal V_j (deep inside the lattice) each component of
    # xbar - x is bounded by the kernel's lattice first moment (see _first_moment_bound), so
    # |error_i| <= sum_k |B_ik| * bound. The continuous kernel's first moment is 0 (W is even):
    # the bound is the lattice's quadrature error, a small fraction of dx.
    w, _ = lattice_world(velocity=_linear(A, B))
    bound = _first_moment_bound(w.h, w.spacing)
    assert bound < 0.05 * w.spacing  # it is small: a grossly wrong weight would exceed it
    rng = np.random.default_rng(7)
    pts = rng.uniform(2.5, 9.5, (400, 2))
    err = w.sample(pts, "velocity")["velocity"] - _linear(A, B)(pts)
    limit = np.abs(B).sum(1) * bound + 1e-13
    assert (np.abs(err) <= limit).all(), np.abs(err).max(0) / limit


def test_no_fluid_strictly_within_the_support_gives_nan():
    # one particle at the origin, support radius 2h = 1: at r = 0.999 the interpolant is that
    # particle's value (one weight: w f / w = f up to one rounding); at r = 1 (W = 0 and not
    # strictly within) and beyond it is NaN in every field
    w = sloshy.SphWorld(gravity=(0.0, 0.0), sound_speed=10.0)
    w.add_fluid([[0.0, 0.0]], [[0.4, -0.6]])
    got = w.sample([[0.999, 0.0], [1.0, 0.0], [0.0, -1.0], [5.0, 5.0]])
    np.testing.assert_allclose(got["velocity"][0], [0.4, -0.6], rtol=1e-15)
    assert got["density"][0] == pytest.approx(w.densities[0], rel=1e-15)
    assert got["pressure"][0] == pytest.approx(w.pressures[0], rel=1e-15, abs=1e-12)
    for name in FIELDS:
        assert np.isnan(got[name][1:]).all(), name
    # an empty world has no interpolant anywhere
    empty = sloshy.SphWorld().sample([[0.0, 0.0]])
    assert all(np.isnan(v).all() for v in empty.values())


# --------------------------------------------------------------------------- oracles


def _settled_tank(precision="f64") -> sloshy.SphWorld:
    """A 12 x 8 tank filled 4 deep, 400 steps into settling (the seed's start: the fluid first
    expands, pressures zero, then comes back under pressure)."""
    w = scenes.hydrostatic_tank(12, 8, 4, precision=precision)
    w.step(400)
    return w


def test_pressure_in_a_tank_matches_brute_force():
    # the same formula evaluated densely in numpy: only the summation order differs, so the
    # difference is round-off of about 13 terms, far below 1e-12 of the pressure scale
    w = _settled_tank()
    assert np.abs(w.pressures).max() > 1.0
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0.5, 11.5, 50), rng.uniform(0.5, 6.0, 50)])
    got, want = w.sample(pts), brute_force(w, pts)
    assert np.isfinite(want["pressure"]).sum() > 40  # most points are in or near the fluid
    values = {"pressure": w.pressures, "velocity": w.velocities, "density": w.densities}
    for name in FIELDS:
        scale = np.abs(values[name]).max()
        np.testing.assert_allclose(
            got[name], want[name], rtol=1e-12, atol=1e-12 * scale, equal_nan=True, err_msg=name
        )


def test_an_f32_world_matches_brute_force_to_its_precision():
    # An f32 world computes distances and W in f32 (the values f_j and V_j are the same f32
    # numbers on both sides, and the sums run in f64). Each of the ~13 weights then carries an
    # absolute error of at most about 10 roundings of sigma V (10 * 6e-8 * 0.45 < 3e-7), and the
    # interpolant's error is sum_j dw_j (f_j - f) / sum_j w_j <= 13 * 3e-7 * range(f) / 0.9
    # (the weights sum to about 1 inside the fluid) < 5e-6 range(f). The points are f32
    # numbers, so that both sides sample the same points.
    w = _settled_tank("f32")
    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(2.5, 9.5, 50), rng.uniform(2.5, 3.5, 50)])  # interior
    pts = pts.astype(np.float32).astype(np.float64)
    got, want = w.sample(pts), brute_force(w, pts)
    values = {"pressure": w.pressures, "velocity": w.velocities, "density": w.densities}
    for name in FIELDS:
        spread = np.ptp(values[name], axis=0)
        atol = 5e-6 * spread + 1e-12 * np.abs(want[name])
        assert (np.abs(got[name] - want[name]) <= atol).all(), name


def test_a_periodic_probe_sees_particles_across_the_seam():
    # period [0, 10) along x, the fluid filling it, random velocities, a few steps
    rng = np.random.default_rng(5)
    w = sloshy.SphWorld(
        domain=(0, 0, 10, 6), periodic=(True, False), gravity=(0.0, 0.0), sound_speed=10.0
    )
    x = sloshy.sample_lattice((0, 1), (10, 4), w.spacing)
    w.add_fluid(x, rng.uniform(-1, 1, x.shape))
    w.step(5)
    pts = np.array([[0.05, 3.0], [9.9, 2.2], [0.0, 1.3], [9.99, 4.8], [5.0, 3.0]])
    got, want = w.sample(pts), brute_force(w, pts, period_x=10.0)
    for name in FIELDS:
        np.testing.assert_allclose(got[name], want[name], rtol=1e-12, atol=1e-12, err_msg=name)
    # the images matter: without them the probes at the seam would read other values
    open_ = brute_force(w, pts)
    assert (np.abs(open_["velocity"][:4] - got["velocity"][:4]).max(1) > 1e-6).all()
    # a point outside the period is its image inside it
    shifted = w.sample(pts + [10.0, 0.0])
    for name in FIELDS:
        np.testing.assert_allclose(shifted[name], got[name], rtol=1e-12, atol=1e-12)


def test_results_are_bitwise_equal_for_1_and_2_threads():
    # The parallel loop over points hands out chunks of at least 256 (particles::MIN_LEN):
    # 3000 points make 11 or more chunks, so with two threads both take part.
    def run(threads):
        w = scenes.hydrostatic_tank(24, 16, 8, threads=threads)
        w.step(20)
        rng = np.random.default_rng(6)
        pts = rng.uniform(0, 24, (3000, 2))
        return w.sample(pts)

    a, b = run(1), run(2)
    for name in FIELDS:
        np.testing.assert_array_equal(a[name].view(np.uint64), b[name].view(np.uint64))


# --------------------------------------------------------------------------- the API


def test_sample_returns_the_asked_fields_with_their_shapes():
    w, _ = lattice_world(size=(3.0, 3.0))
    got = w.sample([[1.0, 1.0], [2.0, 1.5], [1.2, 2.2]])
    assert list(got) == list(FIELDS) == list(scenes.PROBE_FIELDS)
    assert got["pressure"].shape == got["density"].shape == (3,)
    assert got["velocity"].shape == (3, 2)
    assert all(v.dtype == np.float64 for v in got.values())
    assert list(w.sample([[1.0, 1.0]], ["density", "pressure"])) == ["density", "pressure"]
    assert w.sample(np.empty((0, 2)), "velocity")["velocity"].shape == (0, 2)
    # a point is a point: an int array and a float32 array give the float64 result
    np.testing.assert_array_equal(
        w.sample(np.array([[1, 2]]))["density"],
        w.sample(np.array([[1, 2]], np.float32))["density"],
    )


@pytest.mark.parametrize(
    ("points", "fields", "error", "message"),
    [
        ([[1.0, 1.0], [np.nan, 1.0]], FIELDS, ValueError, r"^points: row 1 is not finite"),
        ([[1.0, np.inf]], FIELDS, ValueError, r"^points: row 0 is not finite"),
        ([[1.0, 1.0, 1.0]], FIELDS, ValueError, r"^points: must have shape \(N, 2\)"),
        ([1.0, 2.0], FIELDS, ValueError, r"^points: must have shape"),
        ([["a", "b"]], FIELDS, TypeError, r"^points: must be real numbers"),
        (
            [[1.0, 1.0]],
            ("pressure", "vorticity"),
            ValueError,
            r'^fields: must be "pressure", "velocity" or "density", got "vorticity"',
        ),
        ([[1.0, 1.0]], [1], TypeError, r"^fields: must be a field name"),
        ([[1.0, 1.0]], 3, TypeError, r"^fields: must be a field name"),
    ],
)
def test_bad_input_is_rejected_by_name_and_changes_nothing(points, fields, error, message):
    w, _ = lattice_world(size=(3.0, 3.0))
    w.step(2)
    before = snapshot(w)
    with pytest.raises(error, match=message):
        w.sample(points, fields)
    assert_same_state(before, snapshot(w))


def test_f32_rejects_points_it_cannot_hold():
    w, _ = lattice_world(size=(3.0, 3.0), precision="f32")
    with pytest.raises(ValueError, match=r"^points: row 0 is not finite in precision f32"):
        w.sample([[1e39, 0.0]])


# --------------------------------------------------------------------------- scene files


PROBE_SCENE = """
[world]
h = 0.5
domain = [0, 0, 6, 5]

[[box]]
lower = [0, 0]
size = [6, 5]

[[fluid]]
lower = [1, 1]
size = [2, 2]

[[probe]]
name = "a"
points = [[1.5, 1.5], [5.5, 4.5]]
fields = ["pressure"]

[[probe]]
line = {start = [1, 1.25], end = [3, 1.25], n = 3}
"""


def test_scene_probes_come_back_in_the_run_options():
    w, run = scenes.build(tomllib.loads(PROBE_SCENE))
    assert run == {
        "probes": [
            {"name": "a", "points": [[1.5, 1.5], [5.5, 4.5]], "fields": ["pressure"]},
            {
                "name": "probe1",
                "points": [[1.0, 1.25], [2.0, 1.25], [3.0, 1.25]],
                "fields": list(FIELDS),
            },
        ]
    }
    assert w.n_fluid == 16


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (('name = "a"', 'name = "a"\ncolour = 1'), r"s\.toml:16: probe\[0\]\.colour: unknown key"),
        (
            ("points = [[1.5, 1.5], [5.5, 4.5]]", "points = []"),
            r"s\.toml:16: probe\[0\]\.points: must be a list",
        ),
        (
            ("points = [[1.5, 1.5], [5.5, 4.5]]", "points = [[1.5, nan]]"),
            r"s\.toml:16: probe\[0\]\.points: row 0 is not finite",
        ),
        (
            ('fields = ["pressure"]', 'fields = ["vorticity"]'),
            r's\.toml:17: probe\[0\]\.fields: must be "pressure", "velocity" or "density"',
        ),
        (('fields = ["pressure"]', "fields = []"), r"s\.toml:17: probe\[0\]\.fields: must name"),
        (("n = 3", "n = 1"), r"s\.toml:20: probe\[1\]\.line\.n: must be an integer >= 2"),
        (("start = [1, 1.25]", "start = [1]"), r"s\.toml:20: probe\[1\]\.line\.start: must be two"),
        (("n = 3}", "n = 3, m = 2}"), r"s\.toml:20: probe\[1\]\.line\.m: unknown key"),
        (("line = {", 'name = "a"\nline = {'), r"s\.toml:20: probe\[1\]\.name: 'a' is already"),
        (
            ("line = {", "points = [[1, 1]]\nline = {"),
            r"s\.toml:19: probe\[1\]: give points or line, not both",
        ),
        (
            ("points = [[1.5, 1.5], [5.5, 4.5]]\n", ""),
            r"s\.toml:14: probe\[0\]: missing points or line",
        ),
    ],
)
def test_probe_errors_name_the_file_line_and_key(tmp_path, change, message):
    p = tmp_path / "s.toml"
    p.write_text(PROBE_SCENE.replace(*change, 1))
    with pytest.raises(scenes.SceneError, match=message):
        scenes.load(p)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_writes_probes_csv_replaces_and_resumes_it(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(PROBE_SCENE)
    out = tmp_path / "o"
    args = ["run", str(scene), "--steps", "4", "--every", "2", "--format", "npz", "--no-render"]
    assert main([*args, "--out", str(out)]) == 0
    path = out / "probes.csv"
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    assert header == ["time", "step", "probe", "index", "x", "y", "pressure", "velocity_x",
                      "velocity_y", "density"]  # fmt: skip
    rows = _rows(path)
    # frames at steps 0, 2, 4; per frame probe "a" (2 points) then probe1 (3 points)
    assert [int(r["step"]) for r in rows] == [s for s in (0, 2, 4) for _ in range(5)]
    assert [(r["probe"], int(r["index"])) for r in rows[:5]] == [
        ("a", 0), ("a", 1), ("probe1", 0), ("probe1", 1), ("probe1", 2)
    ]  # fmt: skip
    assert [float(r["x"]) for r in rows[2:5]] == [1.0, 2.0, 3.0]
    # probe "a" samples pressure only; its second point has no fluid near it
    assert all(r["velocity_x"] == r["density"] == "" for r in rows if r["probe"] == "a")
    assert rows[1]["pressure"] == "nan" and rows[0]["pressure"] not in ("", "nan")
    # the last frame's values are the world's, written to round-trip
    w = sloshy.SphWorld.load(out / "checkpoint.npz")
    last = rows[-5:]
    want = w.sample([[1.0, 1.25], [2.0, 1.25], [3.0, 1.25]])
    assert [float(r["density"]) for r in last[2:]] == want["density"].tolist()
    assert [float(r["velocity_y"]) for r in last[2:]] == want["velocity"][:, 1].tolist()
    assert float(last[0]["pressure"]) == w.sample([[1.5, 1.5]], "pressure")["pressure"][0]
    assert float(last[0]["time"]) == w.time and int(last[0]["step"]) == w.steps == 4
    # --resume appends the following frames
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--steps", "2",
                 "--no-render"]) == 0  # fmt: skip
    assert [int(r["step"]) for r in _rows(path)] == [s for s in (0, 2, 4, 6) for _ in range(5)]
    # a new run in the same folder replaces the file; one without probes removes it
    assert main([*args, "--out", str(out)]) == 0
    assert len(_rows(path)) == 15
    scene.write_text(PROBE_SCENE.split("[[probe]]")[0])
    assert main([*args, "--out", str(out)]) == 0
    assert not path.exists()
