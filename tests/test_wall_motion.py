"""Wall motion laws evaluated in the core each step (sine, table, rotation): the walls follow
their law to round-off, their velocity is its derivative, checkpoints resume bitwise, bad laws
are refused naming the argument, and scene files write them as motion = {...}."""

from __future__ import annotations

import numpy as np
import pytest

import sloshy
from conftest import steps_until_split
from sloshy import checkpoint, scenes

DX = 0.1


def _tank(motion, moving=None, threads=2, fluid=(1.4, 0.5)) -> sloshy.SphWorld:
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, -9.81), threads=threads, domain=(-1, -1, 3, 3))
    w.add_boundary(sloshy.sample_box_walls((0, 0), (2, 1.5), DX, 3), motion=motion, moving=moving)
    w.add_fluid(sloshy.sample_lattice((0.3, 0.3), fluid, DX))
    return w


SINE = {"sine": {"amplitude": (0.05, 0.02), "period": 0.8, "phase": 0.3}}
TABLE = {"table": [[0.0, 0.0, 0.0], [0.1, 0.4, 0.0], [0.3, -0.2, 0.1], [0.4, 0.0, 0.0]]}
ROTATE = {"rotate": {"centre": (1.0, 0.75), "omega": 0.7}}


def _sine(t: float) -> tuple[np.ndarray, np.ndarray]:
    a, w, phi = np.array([0.05, 0.02]), 2 * np.pi / 0.8, 0.3
    return a * (np.sin(w * t + phi) - np.sin(phi)), a * w * np.cos(w * t + phi)


def _table(t: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact integral of TABLE's piecewise-linear velocity (by the trapezoid rule on a fine
    grid of the same pieces, exact for linear pieces), and the velocity."""
    rows = np.array(TABLE["table"])
    ts = np.union1d(np.linspace(0, min(t, 0.4), 4001), rows[:, 0][rows[:, 0] <= t])
    v = np.stack([np.interp(ts, rows[:, 0], rows[:, k]) for k in (1, 2)], axis=1)
    d = np.trapezoid(v, ts, axis=0) if len(ts) > 1 else np.zeros(2)
    d += np.maximum(t - 0.4, 0) * rows[-1, 1:]  # held at the last row's velocity (0)
    return d, np.array([np.interp(t, rows[:, 0], rows[:, k]) for k in (1, 2)])


@pytest.mark.parametrize(("motion", "law"), [(SINE, _sine), (TABLE, _table)])
def test_a_translating_wall_follows_its_law_to_round_off(motion, law):
    w = _tank(motion)
    x0 = w.boundary_positions
    for _ in range(5):
        w.step(150)
        d, v = law(w.time)
        np.testing.assert_allclose(w.boundary_positions, x0 + d, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w.boundary_velocities, np.tile(v, (len(x0), 1)), atol=1e-12)
    assert w.time == pytest.approx(750 * 5e-4)
    # the fluid moves with its tank: nothing leaks, the world is sane
    assert w.n_fluid == 14 * 5 and np.isfinite(w.positions).all()


@pytest.mark.parametrize("moving", [True, False])
def test_a_rotating_wall_turns_about_its_centre(moving):
    """moving: the walls turn about the centre by omega t, keeping their distances; in place
    (moving=False): they stay and show the viscous term the velocity omega x r (a spinning
    cylinder)."""
    w = _tank(ROTATE, moving=moving, fluid=(0.2, 0.2))
    x0 = w.boundary_positions
    c = np.array([1.0, 0.75])
    w.step(400)
    theta = 0.7 * w.time
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    want = c + (x0 - c) @ rot.T if moving else x0
    np.testing.assert_allclose(w.boundary_positions, want, rtol=0, atol=1e-12)
    r = w.boundary_positions - c
    np.testing.assert_allclose(w.boundary_velocities, 0.7 * np.stack([-r[:, 1], r[:, 0]], 1),
                               rtol=0, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.hypot(*r.T), np.hypot(*(x0 - c).T), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "motion",
    [
        SINE,
        TABLE,
        ROTATE,
        {"rotate": {"centre": (1.0, 0.75), "sine": {"amplitude": 0.1, "period": 0.5}}},
        {"rotate": {"centre": (1.0, 0.75), "table": [[0.0, 0.0], [0.2, 1.0], [0.4, 0.0]]}},
    ],
)
def test_a_checkpoint_resumes_a_law_bitwise(tmp_path, motion):
    a = _tank(motion)
    a.step(300)
    b = checkpoint.load(checkpoint.save(a, tmp_path / "c.npz"))
    assert b.boundary_motions()["motions"] == a.boundary_motions()["motions"]
    np.testing.assert_array_equal(b.boundary_positions, a.boundary_positions)
    a.step(300)
    b.step(300)
    for k in ("positions", "velocities", "boundary_positions", "boundary_velocities"):
        np.testing.assert_array_equal(getattr(b, k), getattr(a, k))


def test_laws_mix_with_plain_walls_in_insertion_order(tmp_path):
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, -9.81), domain=(-1, -1, 3, 3))
    fixed = w.add_boundary(sloshy.sample_box_walls((0, 0), (2, 1.5), DX, 3))
    paddle = w.add_boundary(sloshy.sample_lattice((0.9, 0.35), (0.2, 0.4), DX), motion=ROTATE)
    lid = w.add_boundary(sloshy.sample_polyline([[0, 1.6], [2, 1.6]], DX, 1), velocity=(1.0, 0.0))
    w.add_fluid(sloshy.sample_lattice((0.3, 0.3), (0.5, 0.5), DX))
    m = w.boundary_motions()
    assert (m["law"][fixed] == -1).all() and (m["law"][paddle] == 0).all()
    assert (m["law"][lid] == -1).all() and len(m["motions"]) == 1
    w.step(100)
    r = checkpoint.load(checkpoint.save(w, tmp_path / "c.npz"))
    np.testing.assert_array_equal(r.boundary_motions()["law"], m["law"])
    w.step(100)
    r.step(100)
    np.testing.assert_array_equal(r.boundary_positions, w.boundary_positions)
    np.testing.assert_array_equal(r.positions, w.positions)
    with pytest.raises(ValueError, match="indices: wall particle .* follows a motion law"):
        w.set_boundary_velocity((0.0, 1.0))
    w.set_boundary_velocity((0.0, 0.0), indices=lid)  # the others can still be set


def test_the_sound_speed_counts_a_laws_peak_speed():
    # 10 x max(free fall of the 0.5-deep fluid plus dx, the fastest wall speed the law reaches)
    fast = {"sine": {"amplitude": (0.5, 0.0), "period": 0.5}}  # peak 2 pi m/s
    w = _tank(fast)
    assert w.sound_speed == pytest.approx(10 * 0.5 * 2 * np.pi / 0.5)
    slow = _tank(SINE)
    assert slow.sound_speed == pytest.approx(10 * np.sqrt(2 * 9.81 * (0.4 + DX)))


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        ({"motion": {"spin": {}}}, ValueError, 'motion: unknown form "spin"'),
        ({"motion": {"sine": {}, "table": []}}, ValueError, "motion: must have exactly one entry"),
        ({"motion": "sine"}, TypeError, "motion: must be a dict"),
        ({"motion": {"sine": {"amplitude": (1, 0)}}}, ValueError, "motion.sine: missing period"),
        (
            {"motion": {"sine": {"amplitude": (1, 0), "period": -1}}},
            ValueError,
            "motion: sine: period must be positive",
        ),  # fmt: skip
        (
            {"motion": {"sine": {"amplitude": 1, "period": 1}}},
            ValueError,
            "motion.sine.amplitude: must be 2 numbers",
        ),  # fmt: skip
        (
            {"motion": {"sine": {"amplitude": (1, 0), "period": 1, "freq": 2}}},
            ValueError,
            "motion.sine.freq: unknown key",
        ),  # fmt: skip
        ({"motion": {"table": [[0, 1, 0]]}}, ValueError, "motion: table: needs at least 2 rows"),
        ({"motion": {"table": [[1, 1, 0], [0, 1, 0]]}}, ValueError, "strictly increasing"),
        ({"motion": {"table": [[0, 1], [1, 1]]}}, ValueError, "motion.table: must be rows of 3"),
        (
            {"motion": {"rotate": {"centre": (0, 0)}}},
            ValueError,
            "motion.rotate: give one of omega, sine or table, got none",
        ),  # fmt: skip
        (
            {"motion": {"rotate": {"centre": (0, 0), "omega": float("nan")}}},
            ValueError,
            "motion: rotate: omega must be finite",
        ),  # fmt: skip
        ({"motion": SINE, "velocity": (1, 0)}, ValueError, "velocity: a wall with a motion law"),
        ({"motion": SINE, "moving": np.array([True, False])}, TypeError, "moving: with a motion"),
    ],
)
def test_bad_laws_are_refused_naming_the_argument(kw, error, match):
    w = sloshy.SphWorld(spacing=DX)
    with pytest.raises(error, match=match):
        w.add_boundary([[0.0, 0.0], [0.1, 0.0]], **kw)
    assert w.n_boundary == 0 and w.boundary_motions()["motions"] == []


def test_threads_split_and_agree_bitwise():
    """A shaken tank large enough that the force pass splits across threads (checked: more
    than one worker computed some step's force pass) gives the same bits on 2 and 3 threads
    as on 1."""

    def tank(threads: int) -> sloshy.SphWorld:
        w = sloshy.SphWorld(spacing=0.01, gravity=(0.0, -9.81), threads=threads, dt=1e-4,
                            domain=(-1, -1, 3, 3))  # fmt: skip
        w.add_boundary(sloshy.sample_box_walls((0, 0), (2, 1.0), 0.01, 3), motion=SINE)
        w.add_fluid(sloshy.sample_lattice((0.03, 0.03), (1.94, 0.4), 0.01))
        return w

    for threads in (2, 3):
        w = tank(threads)
        workers = steps_until_split(w, 20, 800)
        assert max(workers) >= 2, workers
        one = tank(1)
        one.step(len(workers))
        assert one.force_pass_threads == 1
        for name in ("positions", "velocities", "boundary_positions"):
            np.testing.assert_array_equal(getattr(one, name), getattr(w, name), err_msg=name)


def test_scene_files_write_laws_and_tables_from_files(tmp_path):
    (tmp_path / "piston.csv").write_text("t, vx, vy\n0, 0, 0\n0.1, 0.5, 0\n0.2, 0, 0\n")
    (tmp_path / "s.toml").write_text(
        "[world]\nspacing = 0.1\ndomain = [-1, -1, 3, 3]\n"
        "[[box]]\nlower = [0, 0]\nsize = [2, 1.5]\nmotion = {sine = {amplitude = [0.05, 0], "
        "period = 0.8}}\n"
        '[[wall]]\npoints = [[0.5, 0.3], [0.5, 1.2]]\nlayers = 2\nmotion = {file = "piston.csv"}\n'
        "[[polygon]]\npoints = [[1.2, 0.6], [1.4, 0.6], [1.4, 0.8]]\nmoving = false\n"
        "motion = {rotate = {centre = [1.3, 0.7], omega = 2.0}}\n"
        "[[fluid]]\nlower = [0.6, 0.3]\nsize = [0.5, 0.3]\n"
    )
    w, _ = scenes.load(tmp_path / "s.toml")
    m = w.boundary_motions()
    assert [next(iter(d)) for d in m["motions"]] == ["sine", "table", "rotate"]
    assert m["motions"][1]["table"] == [[0.0, 0.0, 0.0], [0.1, 0.5, 0.0], [0.2, 0.0, 0.0]]
    moving = w.boundary_moving
    assert moving[m["law"] == 0].all() and moving[m["law"] == 1].all()
    assert not moving[m["law"] == 2].any()
    x0 = w.boundary_positions
    w.step(600)  # 0.3 s: the piston has moved 0.05 (the table's integral) and stopped
    piston = m["law"] == 1
    moved = w.boundary_positions[piston] - x0[piston]
    np.testing.assert_allclose(moved, np.tile([0.05, 0.0], (len(moved), 1)), atol=1e-12)
    for bad, match in [
        ("motion = {sine = {amplitude = [1, 0]}}", "box\\[0\\]\\.motion.sine: missing period"),
        ('motion = {file = "none.csv"}', "box\\[0\\].motion: file: .*none.csv: no such file"),
        (
            "velocity = [1, 0]\nmotion = {rotate = {centre = [0, 0], omega = 1}}",
            "box\\[0\\].velocity: a wall with a motion law",
        ),  # fmt: skip
    ]:
        (tmp_path / "b.toml").write_text(
            f"[world]\nspacing = 0.1\n[[box]]\nlower = [0, 0]\nsize = [2, 1.5]\n{bad}\n"
        )
        with pytest.raises(scenes.SceneError, match=match):
            scenes.load(tmp_path / "b.toml")


def test_a_periodic_world_takes_translations_and_refuses_rotations(tmp_path):
    """Periodic x: a shaken floor straddling the seam, added after the run has started and
    saved at once, resumes bitwise; a rotation has no one centre across a seam: refused."""
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, -9.81), periodic=(True, False),
                        domain=(0, -1, 2, 3))  # fmt: skip
    w.add_boundary(sloshy.sample_lattice((0.0, 0.0), (2.0, 0.3), DX))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.3), (2.0, 0.5), DX))
    w.step(50)
    t0 = w.time
    # a plate across the seam at x = 2 (given partly outside the box: wrapped into it)
    plate = np.column_stack([np.arange(1.55, 2.45, DX), np.full(9, 1.2)])
    ids = w.add_boundary(plate, motion=SINE)
    r = checkpoint.load(checkpoint.save(w, tmp_path / "c.npz"))
    np.testing.assert_array_equal(r.boundary_positions, w.boundary_positions)
    for world in (w, r):
        world.step(100)
    np.testing.assert_array_equal(r.boundary_positions, w.boundary_positions)
    np.testing.assert_array_equal(r.positions, w.positions)
    # the plate is where the law puts it, modulo the period
    d = _sine(w.time)[0] - _sine(t0)[0]
    want = plate + d
    got = w.boundary_positions[ids]
    off_x = (got[:, 0] - want[:, 0] + 1.0) % 2.0 - 1.0  # the x offset, modulo the period
    np.testing.assert_allclose(off_x, 0.0, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], want[:, 1], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="motion: a rotation is not supported in a periodic"):
        w.add_boundary([[1.0, 2.0]], motion=ROTATE)


def test_walls_added_in_a_run_resume_bitwise_from_a_checkpoint_taken_at_once(tmp_path):
    w = _tank(None, fluid=(0.5, 0.5))
    w.step(37)
    w.add_boundary(sloshy.sample_lattice((0.9, 0.8), (0.2, 0.3), DX), motion=ROTATE)
    r = checkpoint.load(checkpoint.save(w, tmp_path / "c.npz"))
    np.testing.assert_array_equal(r.boundary_positions, w.boundary_positions)
    np.testing.assert_array_equal(r.boundary_velocities, w.boundary_velocities)
    w.step(50)
    r.step(50)
    np.testing.assert_array_equal(r.boundary_positions, w.boundary_positions)
    np.testing.assert_array_equal(r.positions, w.positions)


@pytest.mark.parametrize(
    ("motion", "match"),
    [
        ({"rotate": {"centre": (0, 0), "omega": None}}, "motion.rotate: missing omega"),
        ({"sine": {"amplitude": (1, 0), "period": None}}, "motion.sine: missing period"),
        ({"sine": {"amplitude": (1, 0), "period": 1e-320}}, "motion: its peak speed"),
    ],
)
def test_missing_or_unbounded_numbers_are_refused(motion, match):
    w = sloshy.SphWorld(spacing=DX)
    with pytest.raises(ValueError, match=match):
        w.add_boundary([[0.0, 0.0]], motion=motion)


def test_a_motion_table_file_refuses_a_bad_row_instead_of_dropping_it(tmp_path):
    for text, match in [
        ("0, 0, 0\n0.l, 1, 0\n", r"piston.csv:2: not a number"),  # a typo in a row
        ("O, 0, 0\n0.1, 1, 0\n", r"piston.csv:1: not a number"),  # in the first: not a header
        ("t, vx, vy\ntime, u, v\n0, 0, 0\n", r"piston.csv:2: not a number"),  # two headers
        ("t, vx\n0, 0\n1, 1\n", r"piston.csv:2: rows must be t, vx, vy"),
    ]:
        (tmp_path / "piston.csv").write_text(text)
        (tmp_path / "s.toml").write_text(
            "[world]\nspacing = 0.1\n[[wall]]\npoints = [[0, 0], [0, 1]]\nlayers = 1\n"
            'motion = {file = "piston.csv"}\n'
        )
        with pytest.raises(scenes.SceneError, match=match):
            scenes.load(tmp_path / "s.toml")


def test_an_accelerating_tank_is_a_tank_at_rest_under_a_stronger_gravity():
    """Equivalence: a tank accelerating upwards at a = 2 g (a velocity table from rest) is,
    in its own frame, a tank at rest under gravity 3 g, so the Adami walls' pressure, which
    extrapolates the fluid's with (g - a_w) (Adami et al. 2012, eq. 27), must be the same in
    both: from one floor layer to the next it grows by rho 3 g dx (with g alone, as before the
    walls could accelerate, by rho g dx). What is left between the two is first order in dt:
    the fluid's symplectic Euler against the wall's exact law (measured at t = 0.5: 1.8 % at
    dt = 1e-4, 0.44 % at 2.5e-5), so at dt = 2.5e-5 the layers' means agree within 1 %."""
    a, dx = 2 * 9.8, 0.02
    common = dict(spacing=dx, kernel="quintic_spline", sound_speed=50.0, dt=2.5e-5,
                  start="lattice", wall_layers=3)  # fmt: skip
    up = {"table": [[0.0, 0.0, 0.0], [10.0, 0.0, 10 * a]]}
    moving = sloshy.scenes.hydrostatic_tank(0.5, 0.8, 0.3, motion=up, **common)
    still = sloshy.scenes.hydrostatic_tank(0.5, 0.8, 0.3, gravity=(0.0, -3 * 9.8), **common)
    for w in (moving, still):
        w.step_until(0.5)
    rise = a * moving.time**2 / 2  # the table's exact displacement
    y = still.boundary_positions
    np.testing.assert_allclose(moving.boundary_positions[:, 1] - rise, y[:, 1], atol=1e-9)
    means = []
    for layer in range(3):  # the floor's layers under the fluid, away from the side walls
        rows = (np.abs(y[:, 1] - (layer + 0.5) * dx) < 1e-6) & (y[:, 0] > 0.1) & (y[:, 0] < 0.4)
        assert rows.sum() > 10
        means.append(
            (moving.boundary_pressures[rows].mean(), still.boundary_pressures[rows].mean())
        )
    for p_moving, p_still in means:
        assert p_moving == pytest.approx(p_still, rel=0.01)
    rho_3g_dx = moving.rest_density * 3 * 9.8 * dx
    for deeper, upper in zip(means, means[1:], strict=False):
        assert deeper[0] - upper[0] == pytest.approx(rho_3g_dx, rel=0.02)


def _paddle_world(threads: int = 2) -> tuple[sloshy.SphWorld, np.ndarray]:
    """A tank at rest with a paddle (a column of wall particles) that starts without a law."""
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, -9.81), threads=threads, domain=(-1, -1, 3, 3))
    w.add_boundary(sloshy.sample_box_walls((0, 0), (2, 1.5), DX, 3))
    paddle = w.add_boundary(sloshy.sample_polyline([(0.6, 0.3), (0.6, 1.0)], DX, 2), moving=True)
    w.add_fluid(sloshy.sample_lattice((0.7, 0.3), (1.0, 0.5), DX))
    return w, paddle


def test_a_law_set_on_a_live_world_moves_the_walls_from_where_they_are():
    """set_boundary_motion: a paddle at rest until t = 0.2, then on the sine law from where it
    is (x(t) = x(0.2) + d(t) - d(0.2), velocity the law's), then released at t = 0.5 (it
    stands still there); the box, given no law, is not touched."""
    w, paddle = _paddle_world()
    w.step_until(0.2)
    x0, t0 = w.boundary_positions[paddle], w.time
    box = w.boundary_positions[: paddle[0]]
    w.set_boundary_motion(SINE, paddle)
    w.step_until(0.5)
    d, v = _sine(w.time)
    d0, _ = _sine(t0)
    np.testing.assert_allclose(w.boundary_positions[paddle], x0 + d - d0, atol=1e-12)
    np.testing.assert_allclose(w.boundary_velocities[paddle], np.tile(v, (len(paddle), 1)),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(w.boundary_positions[: paddle[0]], box)
    motions = w.boundary_motions()
    assert motions["motions"] == [SINE] and set(motions["law"][paddle]) == {0}
    # released: no law, at rest where it was
    w.set_boundary_motion(None, paddle)
    here = w.boundary_positions[paddle]
    w.step(50)
    np.testing.assert_array_equal(w.boundary_positions[paddle], here)
    assert not w.boundary_velocities[paddle].any()
    w.set_boundary_velocity((0.1, 0.0), paddle)  # now it takes a velocity again


def test_a_checkpoint_after_a_live_law_resumes_bitwise(tmp_path):
    w, paddle = _paddle_world()
    w.step_until(0.1)
    # the fixed box and the moving paddle under one law: a run of one law with both flags
    w.set_boundary_motion(ROTATE)
    w.step(100)
    resumed = sloshy.SphWorld.load(w.save(tmp_path / "ck.npz"))
    for world in (w, resumed):
        world.step(100)
    np.testing.assert_array_equal(resumed.positions, w.positions)
    np.testing.assert_array_equal(resumed.boundary_positions, w.boundary_positions)


@pytest.mark.parametrize(
    ("motion", "indices", "error", "match"),
    [
        ({"sine": {"amplitude": (1, 0), "period": 0}}, None, ValueError, "motion: sine: period"),
        ({"spin": 1.0}, None, ValueError, "motion"),
        (SINE, [10_000], ValueError, "indices: 10000 is not a boundary particle"),
        (SINE, [-1], ValueError, "indices: -1 is negative"),
        (SINE, [0.5], TypeError, "indices: must be integers"),
    ],
)
def test_a_bad_live_law_is_refused_naming_the_argument(motion, indices, error, match):
    w, paddle = _paddle_world()
    w.step(10)
    before = (w.boundary_positions, w.boundary_motions())
    with pytest.raises(error, match=match):
        w.set_boundary_motion(motion, indices)
    np.testing.assert_array_equal(w.boundary_positions, before[0])
    assert w.boundary_motions()["motions"] == before[1]["motions"]


def test_a_released_law_no_longer_sets_the_derived_sound_speed():
    """Before the first step the sound speed derived from the scene counts the fastest law:
    a fast law set on the paddle raises it, and once released (or replaced) it counts no more."""
    w, paddle = _paddle_world()
    calm = w.sound_speed
    fast = {"sine": {"amplitude": (0.5, 0.0), "period": 0.5}}  # 6.3 m/s
    w.set_boundary_motion(fast, paddle)
    assert w.sound_speed == pytest.approx(10 * 0.5 * 2 * np.pi / 0.5)
    w.set_boundary_motion(None, paddle)
    assert w.sound_speed == calm
    w.set_boundary_motion(SINE, paddle)
    assert w.sound_speed == calm  # SINE's peak speed, 0.42 m/s, is below the free fall's
