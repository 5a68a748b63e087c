"""Fluid regions beyond blocks: a polygon of fluid and particles read from a file, from Python
(sloshy.sample_polygon, sloshy.io.read_particles) and from scene files ([[fluid]] points or
file)."""

from __future__ import annotations

import numpy as np
import pytest

import sloshy
from sloshy import io, scenes

DX = 0.5
BASE = {
    "world": {"h": DX, "domain": [0, 0, 20, 12]},
    "box": [{"lower": [0, 0], "size": [20, 12]}],
}
TRIANGLE = [[1.0, 1.0], [9.0, 1.0], [1.0, 9.0]]


def _inside_triangle(p: np.ndarray) -> np.ndarray:
    """The points strictly inside TRIANGLE (x > 1, y > 1, x + y < 10)."""
    return (p[:, 0] > 1) & (p[:, 1] > 1) & (p[:, 0] + p[:, 1] < 10)


def test_a_polygon_of_fluid_fills_it_on_the_lattice():
    w, _ = scenes.build(BASE | {"fluid": [{"points": TRIANGLE, "velocity": [1.0, -0.5]}]})
    x = w.positions
    assert _inside_triangle(x).all()
    # every lattice point (cell centres (i + 1/2) dx) inside is there: count them directly
    c = (np.arange(40) + 0.5) * DX
    grid = np.stack(np.meshgrid(c, c), axis=-1).reshape(-1, 2)
    assert w.n_fluid == _inside_triangle(grid).sum() == 120  # area 32 / dx^2 = 128 less the rim
    np.testing.assert_array_equal(x, sloshy.sample_polygon(TRIANGLE, DX))
    np.testing.assert_array_equal(w.velocities, np.tile([1.0, -0.5], (w.n_fluid, 1)))


def test_a_square_polygon_is_the_block_of_the_same_square():
    square = [[1.0, 1.0], [9.0, 1.0], [9.0, 9.0], [1.0, 9.0]]
    a, _ = scenes.build(BASE | {"fluid": [{"points": square}]})
    b, _ = scenes.build(BASE | {"fluid": [{"lower": [1, 1], "size": [8, 8]}]})
    assert a.n_fluid == 256
    order = lambda x: x[np.lexsort((x[:, 0], x[:, 1]))]  # noqa: E731
    np.testing.assert_array_equal(order(a.positions), order(b.positions))


@pytest.mark.parametrize(
    ("text", "x", "v"),
    [
        ("x,y\n2.25,2.25\n3.25,2.75\n", [[2.25, 2.25], [3.25, 2.75]], None),
        ("2.25, 2.25\n3.25, 2.75\n", [[2.25, 2.25], [3.25, 2.75]], None),
        (
            "# x y vx vy\n2.25,2.25,1,0\n\n3.25,2.75,0,1 # last\n",
            [[2.25, 2.25], [3.25, 2.75]],
            [[1, 0], [0, 1]],
        ),  # fmt: skip
        # named columns in any order, others ignored, u/v for vx/vy
        ("id, v, y, u, x\n7, 0.5, 2.25, -1, 2.75\n", [[2.75, 2.25]], [[-1, 0.5]]),
    ],
)
def test_csv_particles(tmp_path, text, x, v):
    f = tmp_path / "p.csv"
    f.write_text(text)
    got_x, got_v = io.read_particles(f)
    np.testing.assert_array_equal(got_x, x)
    if v is None:
        assert got_v is None
    else:
        np.testing.assert_array_equal(got_v, v)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1,2\n3\n", r"p.csv:2: 1 columns, the first row has 2"),
        ("1,2,3\n", "rows of x, y or x, y, vx, vy"),
        ("x,z\n1,2\n", "the header must name x and y"),
        ("x,y,vx\n1,2,3\n", "the header must name x and y .and vx, vy"),
        ("x,y\n1,2,3\n", "the header has 2 columns, the rows 3"),
        ("1,2\n1,two\n", "not a number"),
        ("1,2\nnan,2\n", r"positions are not all finite \(row 1\)"),
        ("x,y\n", r"positions must be \(N, 2\) with N >= 1"),
    ],
)
def test_bad_csv_names_the_file_and_what_is_wrong(tmp_path, text, match):
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        io.read_particles(f)


def test_other_files_are_refused_by_suffix_and_missing_ones_named(tmp_path):
    with pytest.raises(ValueError, match=r"particle files are \.csv, \.txt, \.npz, \.vtu"):
        io.read_particles(tmp_path / "p.xyz")
    with pytest.raises(FileNotFoundError, match="no such particle file"):
        io.read_particles(tmp_path / "p.csv")
    np.savez(tmp_path / "p.npz", points=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="no array 'positions' .has points"):
        io.read_particles(tmp_path / "p.npz")
    np.savez(tmp_path / "q.npz", positions=np.zeros((2, 2)), velocities=np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"velocities have shape \(3, 2\), positions \(2, 2\)"):
        io.read_particles(tmp_path / "q.npz")


@pytest.mark.parametrize("fmt", ["npz", "vtk"])
def test_a_frame_of_another_run_gives_its_fluid(tmp_path, fmt):
    """A frame written by sloshy.io (fluid and walls) read as particles gives the fluid rows,
    positions and velocities bitwise; a scene file starting from it has that fluid."""
    w, _ = scenes.build(BASE | {"fluid": [{"lower": [1, 1], "size": [4, 4]}]})
    w.step(20)
    path = io.writer(tmp_path / "out", fmt).write(w)
    x, v = io.read_particles(path)
    np.testing.assert_array_equal(x, w.positions)
    np.testing.assert_array_equal(v, w.velocities)
    toml = tmp_path / "restart.toml"
    toml.write_text(
        "[world]\nh = 0.5\ndomain = [0, 0, 20, 12]\n[[box]]\nlower = [0, 0]\nsize = [20, 12]\n"
        f'[[fluid]]\nfile = "out/{path.name}"\n'
    )
    r, _ = scenes.load(toml)  # relative to the scene file's folder
    np.testing.assert_array_equal(r.positions, w.positions)
    np.testing.assert_array_equal(r.velocities, w.velocities)


def test_npz_particles_with_and_without_velocities(tmp_path):
    x = np.array([[2.25, 2.25], [3.25, 2.25]])
    np.savez(tmp_path / "a.npz", positions=x)
    np.savez(tmp_path / "b.npz", positions=x, velocities=[[1.0, 0.0], [0.0, 1.0]])
    spec = BASE | {"fluid": [{"file": "a.npz", "velocity": [0.0, -1.0]}, {"file": "b.npz"}]}
    w, _ = scenes.build(spec, base=tmp_path)
    np.testing.assert_array_equal(w.positions, np.vstack([x, x]))
    np.testing.assert_array_equal(w.velocities, [[0, -1], [0, -1], [1, 0], [0, 1]])


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ({"lower": [1, 1]}, r"fluid\[0\]\.size: missing \(a block needs lower and size\)"),
        ({"lower": [1, 1], "size": [2, 2], "points": TRIANGLE}, r"fluid\[0\]\.lower: give one of"),
        ({}, r"fluid\[0\]\.lower: give one of lower and size .*got none"),
        ({"points": [[0, 0], [1, 1]]}, r"fluid\[0\]\.points: must be a list of at least 3"),
        ({"file": "nope.csv"}, r"fluid\[0\]\.file: .*nope.csv: no such particle file"),
        ({"file": 3}, r"fluid\[0\]\.file: must be a file name, got 3"),
        (
            {"file": "v.csv", "velocity": [0, 1]},
            r"fluid\[0\]\.velocity: the file .* has velocities",
        ),
        ({"file": "bad.csv"}, r"fluid\[0\]\.file: .*bad.csv: rows of x, y or x, y, vx, vy"),
    ],
)
def test_bad_fluid_entries_name_the_key(tmp_path, entry, match):
    (tmp_path / "v.csv").write_text("x,y,vx,vy\n2.25,2.25,1,0\n")
    (tmp_path / "bad.csv").write_text("1,2,3\n")
    with pytest.raises(scenes.SceneError, match=match):
        scenes.build(BASE | {"fluid": [entry]}, base=tmp_path)


def test_a_scene_file_error_names_its_line(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('[world]\nh = 0.5\n\n[[fluid]]\nfile = "missing.npz"\n')
    with pytest.raises(scenes.SceneError, match=r"s\.toml:5: fluid\[0\]\.file: .*missing\.npz"):
        scenes.load(toml)


SOLVERS = ("wcsph", "delta_sph", "dfsph")
WALLS = ("summation", "adami")
KERNELS = ("cubic_spline", "wendland_c2", "quintic_spline")


def _drop(**world) -> tuple[sloshy.SphWorld, dict]:
    spec, text = scenes.read_toml(scenes.scene_files()["drop"])
    spec["world"] |= world
    return scenes.build(spec)


def _drop_or_refused(**world) -> tuple[sloshy.SphWorld, dict]:
    """The drop scene with `world`'s settings; where the pre-flight refuses it (the Wendland
    kernel at h = dx, which the scene's h gives), the setting its message names (h = 1.5 dx),
    which it then passes."""
    w, run = _drop(**world)
    found = w.check()
    if found:
        assert world["kernel"] == "wendland_c2", found
        assert [code for code, _ in found] == ["kernel_resolution"] and "h >= 1.5 dx" in found[0][1]
        w, run = _drop(**world, h=0.75, spacing=DX)
        assert w.check() == []
    return w, run


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("wall_model", WALLS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_drop_scene_falls_freely_until_it_meets_the_pool(solver, wall_model, kernel):
    """The built-in drop scene (a polygon of fluid above a pool), with every solver, wall model
    and kernel: until the drop comes within a support radius of the pool, its particles feel
    only each other, whose pair forces cancel, and gravity, so its centre of mass follows
    symplectic Euler's free fall exactly, y_n = y_0 - g dt^2 n (n + 1) / 2 (1 s here: 4.9 of
    the 7 it falls to the pool's surface, 2.1 from it at the end: more than any kernel's
    support radius, 1.5 for the quintic spline). A setting the pre-flight refuses (with the
    reason) is run with the setting it names."""
    w, run = _drop_or_refused(solver=solver, wall_model=wall_model, kernel=kernel)
    drop = w.positions[:, 1] > 10
    assert drop.sum() == len(sloshy.sample_polygon(_circle(20, 17, 3, 24), w.spacing))
    assert w.n_fluid == 74 * 12 + 112 and run["until"] == 4.0
    y0, x0 = w.positions[drop, 1].mean(), w.positions[drop, 0].mean()
    n, dt = 2000, w.dt
    w.step(n)
    assert w.positions[drop, 1].min() - w.positions[~drop, 1].max() > w.support_radius
    y = w.positions[drop, 1].mean()
    assert y == pytest.approx(y0 - 9.8 * dt * dt * n * (n + 1) / 2, abs=1e-9)
    assert w.positions[drop, 0].mean() == pytest.approx(x0, abs=1e-9)


@pytest.mark.parametrize("wall_model", WALLS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_drop_falls_freely_with_artificial_viscosity_or_is_refused(solver, wall_model):
    """viscosity_model="artificial" in the drop scene: the same exact free fall (the term is
    pairwise antisymmetric), or, with DFSPH, refused before the first step with the reason."""
    kw = {"solver": solver, "wall_model": wall_model, "viscosity_model": "artificial"}
    if solver == "dfsph":
        with pytest.raises(scenes.SceneError, match="viscosity_model: artificial viscosity"):
            _drop(**kw)
        return
    w, _ = _drop(**kw)
    drop = w.positions[:, 1] > 10
    y0, n, dt = w.positions[drop, 1].mean(), 2000, w.dt
    w.step(n)
    assert w.positions[drop, 1].mean() == pytest.approx(
        y0 - 9.8 * dt * dt * n * (n + 1) / 2, abs=1e-9
    )


@pytest.mark.slow
@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("wall_model", WALLS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_drop_scene_splashes_without_gaining_energy(solver, wall_model, kernel):
    """The whole run (4 s): no blow-up, no particle lost, and the kinetic energy never above
    the potential energy the fluid holds above the floor at the start (all it could release;
    the fluid's start on a lattice at rest holds little more, as its compression: the kinetic
    energy at 0.25 s is 0.6 % above the potential energy released by then, under 1 % of this
    bound)."""
    w, run = _drop_or_refused(solver=solver, wall_model=wall_model, kernel=kernel)
    floor = 1.5  # the box's three layers of 0.5
    available = w.mass * 9.8 * float((w.positions[:, 1] - floor).sum())
    for t in np.linspace(0.25, run["until"], 16):
        w.step_until(t)
        assert w.n_fluid == 74 * 12 + 112
        assert w.kinetic_energy() <= available
        assert (w.positions[:, 1] > floor - 0.5 * w.spacing).all()  # none through the floor


def _circle(cx: float, cy: float, r: float, n: int) -> list[list[float]]:
    """The drop scene's polygon: n vertices on the circle, rounded to 4 decimals as written."""
    k = np.arange(n) * 2 * np.pi / n
    return np.round(np.stack([cx + r * np.cos(k), cy + r * np.sin(k)], axis=1), 4).tolist()
