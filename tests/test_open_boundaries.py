"""Open boundaries: emitters feed rows of fluid in, outlets (and an open domain) remove it, and
every fluid particle keeps a stable id while others come and go (issue #14, item 1).

The channel: a floor of three wall layers, an emitter on a vertical line of height H at the
upstream end blowing at U, an outlet box over the last half metre. Its inflow is exact by
construction (rows of H / dx particles, one per dx / U seconds), so in a steady state the
outlet must remove H U / dx^2 particles per second too: mass is conserved, the fluid cannot
pile up without bound in an open channel.
"""

from __future__ import annotations

import numpy as np
import pytest

import sloshy
from conftest import steps_until_split


def channel(
    dx: float = 0.1,
    length: float = 2.0,
    height: float = 0.4,
    speed: float = 1.0,
    **params,
) -> sloshy.SphWorld:
    params = {"time_step": "adaptive", "preflight": "error"} | params
    w = sloshy.SphWorld(spacing=dx, domain=(-0.5, -0.5, length + 1.0, 2.0), **params)
    xs = np.arange(-3 * dx + dx / 2, length, dx)
    floor = np.array([[x, -dx / 2 - k * dx] for k in range(3) for x in xs])
    w.add_boundary(floor)
    w.add_emitter((0.0, 0.0), (0.0, height), (speed, 0.0))
    w.add_outlet((length - 0.5, -1.0), (length + 1.0, 2.0))
    return w


def inflow_rate(dx: float = 0.1, height: float = 0.4, speed: float = 1.0) -> float:
    return round(height / dx) * speed / dx


def test_a_channel_reaches_a_steady_count_and_runs_1e5_steps():
    w = channel()
    counts, removed, times = [], [], []
    for _ in range(100):
        w.step(1000)  # raises DivergenceError on any blow-up, or a particle leaving the domain
        counts.append(w.n_fluid)
        removed.append(w.removed)
        times.append(w.time)
    assert w.steps == 100_000
    # the books balance: every particle emitted is live or removed
    assert w.n_fluid == w.emitted - w.removed
    assert w.total_mass() == pytest.approx(w.mass * w.n_fluid, rel=1e-12)
    # after the fluid has crossed the channel (the second half of the run), the outlet
    # removes what the emitter feeds in: within 2 %
    half = len(times) // 2
    rate_out = (removed[-1] - removed[half]) / (times[-1] - times[half])
    assert rate_out == pytest.approx(inflow_rate(), rel=0.02)
    emitted_rate = w.emitted / w.time
    assert emitted_rate == pytest.approx(inflow_rate(), rel=0.02)
    # and the count is steady: its spread over the second half is a few rows
    assert max(counts[half:]) - min(counts[half:]) <= 0.1 * np.mean(counts[half:])


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
@pytest.mark.parametrize("wall_model", ["summation", "adami"])
@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2", "quintic_spline"])
def test_every_option_keeps_the_books_of_a_channel(solver, wall_model, kernel):
    w = channel(solver=solver, wall_model=wall_model, kernel=kernel)
    w.step_until(8.0)
    assert w.n_fluid == w.emitted - w.removed
    assert w.emitted == pytest.approx(inflow_rate() * w.time, abs=2 * round(0.4 / 0.1))
    # past the transit (about 2 s at 1 m/s over 2 m), what leaves is what comes in
    n4, r4, t4 = w.n_fluid, w.removed, w.time
    w.step_until(16.0)
    rate_out = (w.removed - r4) / (w.time - t4)
    assert rate_out == pytest.approx(inflow_rate(), rel=0.05)
    assert abs(w.n_fluid - n4) <= 0.15 * n4


def test_ids_are_stable_unique_and_every_array_follows_them():
    w = channel()
    w.step_until(3.0)  # emitting and removing by now
    assert w.removed > 0
    for _ in range(50):
        ids0, x0 = w.fluid_ids, w.positions
        w.step()
        ids1, x1, v1 = w.fluid_ids, w.positions, w.velocities
        assert np.all(np.diff(ids1) > 0), "ids unique and ascending: the arrays' order"
        # the particles on both sides of the step are the same ones, row for row: each moved
        # by its new velocity times dt (symplectic Euler), which a mixed-up order would not
        both, i0, i1 = np.intersect1d(ids0, ids1, return_indices=True)
        assert len(both) > 0.9 * len(ids0)
        moved = x1[i1] - x0[i0]
        np.testing.assert_allclose(moved, v1[i1] * w.last_dt, rtol=0, atol=1e-12)
        # new ids are above every id handed out before
        new = np.setdiff1d(ids1, ids0)
        assert new.size == 0 or new.min() > ids0.max()
    # removed ids never come back
    assert w.fluid_ids.min() > 0
    assert len(w.fluid_ids) == w.n_fluid == len(w.positions) == len(w.densities)


def test_buffer_rows_move_at_the_emitter_velocity_and_enter_the_fluid_at_rest_density():
    w = channel(solver="delta_sph")
    w.step_until(1.0)
    (e,) = w.emitters()
    assert e["rows"], "rows in the buffer"
    buffer = np.concatenate([np.arange(a, b) for a, b, _ in e["rows"]])
    ids = w.fluid_ids
    rows = np.searchsorted(ids, buffer)
    assert np.array_equal(ids[rows], buffer)
    np.testing.assert_array_equal(w.velocities[rows], np.tile([1.0, 0.0], (len(rows), 1)))
    # each buffer row is where its distance past the line says, on the lattice along it
    for a, b, across in e["rows"]:
        r = np.searchsorted(ids, np.arange(a, b))
        np.testing.assert_allclose(w.positions[r, 0], across, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w.positions[r, 1], 0.05 + 0.1 * np.arange(b - a), atol=1e-12)
        assert 0.0 <= across < w.support_radius
    # delta-SPH's density is state: the emitted particles start at the lattice's rest density
    # and in the buffer stay within the weakly compressible range (1 %)
    rho = w.densities[rows]
    assert np.all(np.abs(rho / w.rest_density - 1.0) < 0.01)


def test_a_checkpoint_of_an_open_channel_resumes_bitwise(tmp_path):
    for solver in ("wcsph", "delta_sph"):
        w = channel(solver=solver)
        w.step_until(2.5)
        path = w.save(tmp_path / f"{solver}.npz")
        w.step(300)
        r = sloshy.SphWorld.load(path)
        r.step(300)
        assert np.array_equal(r.fluid_ids, w.fluid_ids), solver
        assert np.array_equal(r.positions, w.positions), solver
        assert np.array_equal(r.velocities, w.velocities), solver
        assert (r.removed, r.emitted, r.time) == (w.removed, w.emitted, w.time)
        assert r.outlets() == w.outlets() and r.emitters() == w.emitters()


def test_open_boundaries_are_deterministic_across_threads():
    # 60 x 40 fluid already in the channel and rows of 40: well above the parallel chunks
    def world(threads):
        w = channel(dx=0.05, height=2.0, length=4.0, threads=threads, solver="wcsph")
        x, y = np.meshgrid(np.arange(0.025, 3.0, 0.05) + 0.5, np.arange(0.025, 2.0, 0.05))
        w.add_fluid(np.column_stack([x.ravel(), y.ravel()]))
        return w

    for threads in (2, 3):
        w = world(threads)
        workers = steps_until_split(w, 40, 400)
        assert max(workers) >= 2, f"the work never split across threads: {workers}"
        one = world(1)
        one.step(len(workers))
        assert one.force_pass_threads == 1 and one.emitted > 0
        assert np.array_equal(one.fluid_ids, w.fluid_ids)
        assert np.array_equal(one.positions, w.positions)
        assert np.array_equal(one.velocities, w.velocities)
        assert (one.removed, one.emitted) == (w.removed, w.emitted)


def test_an_open_domain_removes_what_leaves_it():
    # a block of fluid falling out of a domain without a floor
    w = sloshy.SphWorld(spacing=0.1, domain=(0, 0, 2, 2), outside="remove", dt=1e-3)
    x, y = np.meshgrid(np.arange(0.05, 1.0, 0.1), np.arange(0.55, 1.0, 0.1))
    w.add_fluid(np.column_stack([x.ravel(), y.ravel()]))
    n0 = w.n_fluid
    w.step_until(0.5)  # free fall 0.5 g t^2 = 1.2 m: every particle is out below y = 0
    assert w.removed == n0 and w.n_fluid == 0 and len(w.fluid_ids) == 0
    # the same in a closed domain is an error naming the particle
    c = sloshy.SphWorld(spacing=0.1, domain=(0, 0, 2, 2), dt=1e-3)
    c.add_fluid(np.column_stack([x.ravel(), y.ravel()]))
    with pytest.raises(sloshy.DivergenceError, match="left the domain"):
        c.step_until(0.5)
    with pytest.raises(ValueError, match="outside"):
        sloshy.SphWorld(outside="remove")
    with pytest.raises(ValueError, match="outside"):
        sloshy.SphWorld(outside="vanish", domain=(0, 0, 1, 1))


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda w: w.add_emitter((0, 0), (0, 0.4), (0, 1.0)), "velocity"),  # along the line
        (lambda w: w.add_emitter((0, 0), (0, 0.4), (0, 0)), "velocity"),
        (lambda w: w.add_emitter((0, float("nan")), (0, 0.4), (1, 0)), "start"),
        (lambda w: w.add_emitter((0, 0), (0, 9.0), (1, 0)), "end"),  # outside the domain
        (lambda w: w.add_emitter((0, 0), (0, 0.4), (1, 0), spacing=-1.0), "spacing"),
        (lambda w: w.add_emitter((0, 0), (0, 0.4), (1, 0, 0)), "velocity"),
        (lambda w: w.add_outlet((1, 1), (0, 2)), "upper"),
        (lambda w: w.add_outlet((1, float("inf")), (2, 2)), "lower"),
    ],
)
def test_bad_open_boundaries_are_named_and_change_nothing(call, name):
    w = channel()
    before = (w.n_fluid, w.fluid_ids, w.emitters(), w.outlets(), w.positions)
    with pytest.raises((ValueError, TypeError), match=name):
        call(w)
    after = (w.n_fluid, w.fluid_ids, w.emitters(), w.outlets(), w.positions)
    assert before[0] == after[0] and before[2:4] == after[2:4]
    assert np.array_equal(before[1], after[1]) and np.array_equal(before[4], after[4])


def test_dfsph_refuses_an_emitter_with_the_reason():
    w = sloshy.SphWorld(spacing=0.1, solver="dfsph", domain=(-1, -1, 3, 3))
    with pytest.raises(ValueError, match="solver: dfsph cannot take an emitter.*wcsph"):
        w.add_emitter((0, 0), (0, 0.4), (1.0, 0.0))
    assert w.emitters() == [] and w.n_fluid == 0
    # its outlets and open domain work: fluid falling out of a floorless domain is removed
    o = sloshy.SphWorld(spacing=0.1, solver="dfsph", domain=(0, 0, 2, 2), outside="remove")
    o.add_fluid(np.column_stack([np.arange(0.05, 1.0, 0.1), np.full(10, 0.5)]))
    o.add_outlet((0, 0), (2, 0.3))
    o.step_until(0.5)
    assert o.n_fluid == 0 and o.removed == 10 and o.outlets()[0]["removed"] > 0


def test_an_emitter_is_refused_in_a_periodic_world():
    w = sloshy.SphWorld(spacing=0.1, domain=(0, 0, 2, 2), periodic=(True, False))
    with pytest.raises(ValueError, match="periodic"):
        w.add_emitter((0.5, 0.1), (0.5, 0.5), (1.0, 0.0))
    assert w.emitters() == [] and w.n_fluid == 0


@pytest.mark.parametrize("fmt", ["npz", "vtk", "hdf5"])
def test_frames_carry_the_ids(tmp_path, fmt):
    w = channel()
    w.step_until(3.0)
    assert w.removed > 0, "ids are no longer 0, 1, ..."
    with sloshy.io.writer(tmp_path / fmt, fmt) as out:
        out.write(w)
    (frame,) = sloshy.io.read_frames(tmp_path / fmt)
    fluid = frame["kind"] == 0
    assert np.array_equal(frame["id"][fluid], w.fluid_ids)
    assert np.array_equal(frame["id"][~fluid], np.arange(w.n_boundary))
    np.testing.assert_array_equal(frame["positions"][fluid], w.positions)


def _channel_scene(**world) -> sloshy.SphWorld:
    """The built-in channel scene, with `world` keys set in its [world] section."""
    spec, text = sloshy.scenes.read_toml(sloshy.scenes.scene_files()["channel"])
    spec["world"] |= world
    w, _ = sloshy.scenes.build(spec, None if world else text, "channel")
    return w


def test_the_channel_scene_feeds_what_its_file_says():
    """The scene's comments promise 20 rows of 10 a second (0.5 m at 1 m/s, spacing 0.05) and
    fluid that has not yet reached the outlet 2 s in (it starts at x = 0, 4.5 m upstream)."""
    w = _channel_scene()
    w.step_until(2.0)
    first, end, _ = w.emitters()[0]["rows"][0]
    assert end - first == 10
    assert w.emitted == pytest.approx(200 * w.time, abs=10)
    assert w.removed == 0 and w.n_fluid == w.emitted


def test_the_channel_scene_refuses_dfsph_naming_the_reason():
    with pytest.raises(sloshy.scenes.SceneError, match="dfsph cannot take an emitter"):
        _channel_scene(solver="dfsph")


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
@pytest.mark.parametrize("wall_model", ["summation", "adami"])
@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2", "quintic_spline"])
@pytest.mark.parametrize("viscosity_model", ["laminar", "artificial"])
def test_the_channel_scene_is_steady_with_every_option(solver, wall_model, kernel, viscosity_model):
    """The built-in channel at each option (dfsph is refused above). The front reaches the
    outlet 4.5 m downstream after about 4.5 s; the depth along the channel then settles, in
    a time that depends on the friction (measured: the outflow of each 2 s is within 2 % of
    the inflow from t = 10 with WCSPH, from t = 12 with delta-SPH, and from t = 22 with the
    artificial viscosity, whose effective viscosity is far below the laminar 0.08). Once two
    2 s windows in a row are within 2 % (by t = 40), the outlet and the open domain remove
    what the emitter feeds in, within 2 % over the next 6 s, and the count holds within 5 %."""
    w = _channel_scene(solver=solver, wall_model=wall_model, kernel=kernel,
                       viscosity_model=viscosity_model)  # fmt: skip
    w.step_until(6.0)
    steady, last = 0, w.removed
    while steady < 2 and w.time < 40.0:
        w.step_until(w.time + 2.0)
        rate, last = (w.removed - last) / 2.0, w.removed
        steady = steady + 1 if abs(rate / 200.0 - 1.0) < 0.02 else 0
    assert steady == 2, f"not steady by t = {w.time}"
    n0, r0, t0 = w.n_fluid, w.removed, w.time
    w.step_until(t0 + 6.0)
    assert (w.removed - r0) / (w.time - t0) == pytest.approx(200.0, rel=0.02)
    assert abs(w.n_fluid - n0) <= 0.05 * n0
    assert w.n_fluid == w.emitted - w.removed


def test_sloshy_run_channel_writes_frames_as_particles_come_and_go(tmp_path, capsys):
    """`sloshy run channel` to past the first removals, then resumed: the frames' counts
    change with the emitter and outlet, their ids follow the particles, the summary counts
    them, and the resumed run continues bitwise as one run would."""
    from sloshy.cli import main

    out = tmp_path / "run"
    assert main(["run", "channel", "--until", "5", "--out", str(out), "--no-render"]) == 0
    text = capsys.readouterr().out
    w = sloshy.SphWorld.load(out / "checkpoint.npz")
    assert (
        f"open boundaries {w.n_fluid} fluid now, {w.emitted} emitted, {w.removed} removed" in text
    )
    assert w.removed > 0
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--until", "5.5",
                 "--no-render"]) == 0  # fmt: skip
    frames = sloshy.io.read_frames(out)
    counts = [int((f["kind"] == 0).sum()) for f in frames]
    assert counts[0] == 10 and len(set(counts)) > 10  # a row at the start, then more
    last = frames[-1]
    straight = _channel_scene()
    for f in frames[1:]:  # the adaptive steps end on each frame time, as the run's did
        straight.step_until(f["time"])
    fluid = last["kind"] == 0
    np.testing.assert_array_equal(last["id"][fluid], straight.fluid_ids)
    np.testing.assert_array_equal(last["positions"][fluid], straight.positions)


def test_describe_says_what_the_open_boundaries_feed_and_removed():
    w = channel(outside="remove")
    assert "fluid leaving it: removed" in w.describe()
    w.step_until(3.0)
    # 4 particles a row (0.4 m at dx = 0.1), a row each 0.1 m at 1 m/s: 40 a second
    line = f"1 emitter(s) feeding 40 particles/s, 1 outlet(s); {w.emitted} emitted, {w.removed}"
    assert f"open boundaries: {line} removed so far" in w.describe()
    assert "open boundaries" not in sloshy.scenes.dam_break().describe()


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ("[[emitter]]\nstart = [0, 0]\nend = [0, 0.4]", r"emitter\[0\]: missing velocity"),
        ("[[emitter]]\nstart = [0]\nend = [0, 0.4]\nvelocity = [1, 0]",
         r"s\.toml:\d+: emitter\[0\]\.start: must be two numbers"),
        ("[[emitter]]\nstart = [0, 0]\nend = [0, 0.4]\nvelocity = [0, 1]",
         r"emitter\[0\].*velocity.*cross"),
        ("[[emitter]]\nstart = [0, 0]\nend = [0, 0.4]\nvelocity = [1, 0]\nspacing = -1",
         r"emitter\[0\].*spacing"),
        ("[[outlet]]\nlower = [0, 0]", r"outlet\[0\]: missing upper"),
        ("[[outlet]]\nlower = [1, 0]\nupper = [0, 1]", r"outlet\[0\].*upper"),
        ("[[outlet]]\nlower = [0, 0]\nupper = [1, 1]\nwidth = 2",
         r"outlet\[0\]\.width: unknown key"),
    ],
)  # fmt: skip
def test_bad_open_boundary_sections_name_the_line_and_key(tmp_path, section, message):
    path = tmp_path / "s.toml"
    path.write_text("[world]\nspacing = 0.1\ndomain = [-1, -1, 3, 3]\n\n" + section + "\n")
    with pytest.raises(sloshy.scenes.SceneError, match=message):
        sloshy.scenes.load(path)
