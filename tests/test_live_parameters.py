"""Gravity, body force and viscosity set on a live world: validated as the constructor
validates them, effective from the next step, carried by checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

import sloshy
from sloshy import checkpoint

DX = 0.1


def _column(**kw) -> sloshy.SphWorld:
    """A 12 x 12 column in a box, Adami walls (their pressure reads gravity)."""
    kw.setdefault("wall_model", "adami")
    kw.setdefault("gravity", (0.0, -9.81))
    w = sloshy.SphWorld(spacing=DX, threads=2, **kw)
    m = 3 * DX
    w.add_boundary(sloshy.sample_box_walls((-m, -m), (2.4 + 2 * m, 2.0 + 2 * m), DX, 3))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.0), (1.2, 1.2), DX))
    return w


def test_a_lone_particle_falls_with_the_gravity_of_each_step():
    # one particle, no neighbours: its density is W(0) m0 < rho0, the clamped pressure 0, so
    # a = g exactly and symplectic Euler gives v = sum of g dt, x = sum of v dt
    w = sloshy.SphWorld(gravity=(3.0, -1.0), viscosity=0.0, sound_speed=10.0)
    w.add_fluid([[0.0, 0.0]])
    w.step()
    dt = w.dt
    np.testing.assert_allclose(w.velocities[0], [3.0 * dt, -1.0 * dt], rtol=1e-15)
    w.gravity = (-2.0, 0.5)
    w.body_force = (0.0, 1.0)
    assert (w.gravity, w.body_force) == ((-2.0, 0.5), (0.0, 1.0))
    w.step()
    np.testing.assert_allclose(w.velocities[0], [1.0 * dt, 0.5 * dt], rtol=1e-14)
    x1 = np.array([3.0, -1.0]) * dt * dt
    np.testing.assert_allclose(w.positions[0], x1 + np.array([1.0, 0.5]) * dt * dt, rtol=1e-14)


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph", "dfsph"])
def test_set_before_the_first_step_is_bitwise_a_world_built_with_it(solver):
    """Set before the first step, gravity, body force and viscosity give bitwise the run of a
    world constructed with them, the sound speed derived from the scene included."""
    kw = {"solver": solver, "time_step": "adaptive"} if solver == "dfsph" else {"solver": solver}
    a = _column(**kw)
    a.gravity = (1.0, -5.0)
    a.body_force = (0.5, 0.0)
    a.viscosity = 0.01
    b = _column(**kw, gravity=(1.0, -5.0), body_force=(0.5, 0.0), viscosity=0.01)
    assert a.sound_speed == b.sound_speed != _column(**kw).sound_speed
    # 10 x the free fall over the column's extent along a = g + f (its lattice points span
    # 1.1 on each axis, so 1.1 (|ax| + |ay|) / |a|), plus dx
    an = np.hypot(1.5, 5.0)
    assert a.sound_speed == pytest.approx(10 * np.sqrt(2 * an * (1.1 * 6.5 / an + DX)))
    assert a.dt == b.dt and a.describe() == b.describe()
    a.step(30)
    b.step(30)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)


def test_set_in_a_run_is_effective_from_the_next_step_and_checkpoints_carry_it(tmp_path):
    """A change in a run in progress is the same whether made on the running world, on one
    resumed from a checkpoint taken just before it, or saved after it; setting a value to
    itself changes nothing; the sound speed stays fixed from the first step."""
    a = _column()
    a.step(20)
    c0 = a.sound_speed
    before = checkpoint.save(a, tmp_path / "before.npz")
    a.gravity = (2.0, -9.81)
    a.viscosity = 0.02
    after = checkpoint.save(a, tmp_path / "after.npz")
    assert a.sound_speed == c0
    a.step(20)
    b = checkpoint.load(before)
    b.gravity = (2.0, -9.81)
    b.viscosity = 0.02
    b.step(20)
    c = checkpoint.load(after)
    assert (c.gravity, c.viscosity) == ((2.0, -9.81), 0.02)
    c.step(20)
    for w in (b, c):
        np.testing.assert_array_equal(w.positions, a.positions)
        np.testing.assert_array_equal(w.velocities, a.velocities)
    # the change is felt: the run without it differs
    d = checkpoint.load(before)
    d.step(20)
    assert np.abs(d.positions - a.positions).max() > 1e-6
    # assigning the current values (after reading densities, which caches a state) is a no-op
    e = checkpoint.load(before)
    e.step(10)
    _ = e.densities
    e.gravity, e.body_force, e.viscosity = e.gravity, e.body_force, e.viscosity
    e.step(10)
    f = checkpoint.load(before)
    f.step(20)
    np.testing.assert_array_equal(e.positions, f.positions)


@pytest.mark.parametrize(
    ("name", "value", "error", "match"),
    [
        ("gravity", (0.0, float("nan")), ValueError, "gravity: must be finite"),
        ("gravity", (1.0,), ValueError, "gravity"),
        ("gravity", "down", TypeError, "gravity"),
        ("body_force", (float("inf"), 0.0), ValueError, "body_force"),
        ("viscosity", -0.1, ValueError, "viscosity: must be non-negative"),
        ("viscosity", float("nan"), ValueError, "viscosity"),
        ("viscosity", "thick", TypeError, "viscosity"),
        # the sound speed is still derived from the scene: it needs a body acceleration
        ("gravity", (0.0, 0.0), ValueError, "gravity: cannot be set to this value: sound_speed"),
    ],
)
def test_bad_values_raise_naming_the_argument_and_change_nothing(name, value, error, match):
    w = _column()
    before = (w.gravity, w.body_force, w.viscosity, w.sound_speed, w.describe())
    with pytest.raises(error, match=match):
        setattr(w, name, value)
    assert (w.gravity, w.body_force, w.viscosity, w.sound_speed, w.describe()) == before
    w.step(2)  # and it still runs


def test_f32_refuses_a_viscosity_it_cannot_hold():
    w = sloshy.SphWorld(precision="f32", sound_speed=10.0)
    with pytest.raises(ValueError, match="viscosity: gives a value .* precision f32 cannot"):
        w.viscosity = 1e-60
    assert w.viscosity == 0.08


def test_zero_gravity_once_running_and_the_checks_that_follow():
    """After the first step the sound speed is fixed, so gravity may go to zero; a viscosity
    that puts the fixed dt above the viscous stability limit is refused at the next step by
    the time-step check alone (placement checks are for a scene's start)."""
    w = _column(preflight="error")
    w.step()
    w.gravity = (0.0, 0.0)
    w.step()
    w.viscosity = 10.0  # 0.25 h^2 / nu = 4e-4 < dt = 5e-4
    with pytest.raises(sloshy.PreflightError) as e:
        w.step()
    assert [code for code, _ in e.value.findings] == ["dt_above_limit"]
    assert w.steps == 2
    w.viscosity = 0.0  # off: nothing left to refuse
    w.step()
    assert w.steps == 3


# A tilting tank in a scene file: gravity turns by 10 degrees at t = 0.05 and a body force
# pushes from then (two entries of one time) until 0.0751 (within half a fixed step of
# 0.075), the viscosity drops at 0.1 (entries out of time order: they apply in time order).
TILT = """
[world]
spacing = 0.1
wall_model = "adami"
{time_step}

[[box]]
lower = [-0.3, -0.3]
size = [3.0, 2.6]
layers = 3

[[fluid]]
lower = [0.0, 0.0]
size = [1.2, 1.2]

[[change]]
time = 0.1
viscosity = 0.01

[[change]]
time = 0.05
gravity = [1.7018, -9.6514]

[[change]]
time = 0.05
body_force = [0.5, 0.0]

[[change]]
time = 0.0751
body_force = [0.0, 0.0]
"""


def _by_hand(world, t_end):
    """The tilting tank's changes applied from Python, one property assignment each (the
    body force's end at the fixed step nearest 0.0751, 0.075, or at 0.0751 adaptively)."""
    world.step_until(0.05)
    world.gravity = (1.7018, -9.6514)
    world.body_force = (0.5, 0.0)
    world.step_until(0.075 if world.time_step == "fixed" else 0.0751)
    world.body_force = (0.0, 0.0)
    world.step_until(0.1)
    world.viscosity = 0.01
    world.step_until(t_end)
    return world


@pytest.mark.parametrize("time_step", ["", 'time_step = "adaptive"'])
def test_scene_file_changes_are_the_assignments_at_their_times(tmp_path, time_step):
    """[[change]] entries (gravity, body force, viscosity set during a run) applied by
    scenes.advance, as `sloshy run` and sweeps do: bitwise the world whose properties are
    assigned at those times from Python (a fixed dt lands on the step nearest each time, as
    step_until does; an adaptive step shortens to land on it)."""
    path = tmp_path / "tilt.toml"
    path.write_text(TILT.format(time_step=time_step))
    world, run = sloshy.scenes.load(path)
    assert [c["time"] for c in run["changes"]] == [0.05, 0.05, 0.0751, 0.1]
    sloshy.scenes.advance(world, run["changes"], until=0.2)
    by_hand = _by_hand(sloshy.scenes.load(path)[0], 0.2)
    assert world.steps == by_hand.steps
    np.testing.assert_array_equal(world.positions, by_hand.positions)
    assert tuple(world.gravity) == (1.7018, -9.6514) and world.viscosity == 0.01
    # the fluid has felt the tilt: it drifts along +x
    assert world.linear_momentum()[0] > 0
    if not time_step:
        # a fixed dt, frame by frame as `sloshy run` goes (0.0751 lies within half a step
        # after the end of the frame that ends at 0.075), and by steps: the same bits (an
        # adaptive step would shorten to land on each frame: other steps)
        framed, run = sloshy.scenes.load(path)
        for t in np.arange(0.025, 0.2001, 0.025):
            sloshy.scenes.advance(framed, run["changes"], until=float(t))
        np.testing.assert_array_equal(framed.positions, by_hand.positions)
        stepped, run = sloshy.scenes.load(path)
        sloshy.scenes.advance(stepped, run["changes"], steps=by_hand.steps)
        np.testing.assert_array_equal(stepped.positions, by_hand.positions)


def test_sloshy_run_applies_the_changes_and_a_resumed_run_goes_on_with_them(tmp_path, capsys):
    """`sloshy run` stopped before the second change and resumed past it: the frames' states
    are those of one run with the assignments made by hand (run.json keeps the changes)."""
    from sloshy.cli import main

    path = tmp_path / "tilt.toml"
    path.write_text(TILT.format(time_step=""))
    out = tmp_path / "run"
    assert main(["run", str(path), "--until", "0.075", "--every", "25", "--out", str(out),
                 "--no-render"]) == 0  # fmt: skip
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--until", "0.2",
                 "--no-render"]) == 0  # fmt: skip
    last = sloshy.io.read_frames(out)[-1]
    by_hand = _by_hand(sloshy.scenes.load(path)[0], 0.2)
    assert last["step"] == by_hand.steps
    np.testing.assert_array_equal(last["positions"][last["kind"] == 0], by_hand.positions)


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("time = 0.1\nsound_speed = 30", r"change\[0\]\.sound_speed: unknown key; known: time"),
        ("time = 0\ngravity = [0, -1]", r"change\[0\]\.time: must be a positive number"),
        ("gravity = [0, -1]", r"change\[0\]\.time: must be a positive number .* got None"),
        ("time = 0.1", r"change\[0\]: sets nothing; give gravity, body_force, viscosity"),
        ("time = 0.1\ngravity = [1]", r"s\.toml:\d+: change\[0\]\.gravity: "),
        ("time = 0.1\nviscosity = -1", r"s\.toml:\d+: change\[0\]\.viscosity: "),
    ],
)
def test_bad_changes_name_the_line_and_key(tmp_path, entry, message):
    path = tmp_path / "s.toml"
    path.write_text(TILT.format(time_step="").split("[[change]]")[0] + "[[change]]\n" + entry)
    with pytest.raises(sloshy.scenes.SceneError, match=message):
        sloshy.scenes.load(path)


def test_sweeps_and_data_sets_apply_the_scene_changes(tmp_path):
    """A sweep of the tilting tank (two wall slips) ends where the assignments by hand end,
    and a data set of it stores those runs' frames."""
    import h5py

    from sloshy.dataset import make_dataset
    from sloshy.sweep import run_sweep

    (tmp_path / "tilt.toml").write_text(TILT.format(time_step=""))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('[sweep]\nscene = "tilt.toml"\nsteps = 400\nout = "t.csv"\n\n'
                     '[grid]\n"world.wall_slip" = ["no-slip", "free-slip"]\n')  # fmt: skip
    rows, _ = run_sweep(sweep, processes=False, progress=False)
    finals = []
    for row in rows:
        spec, _ = sloshy.scenes.read_toml(tmp_path / "tilt.toml")
        spec["world"] |= {"wall_slip": row["world.wall_slip"], "threads": 1}
        by_hand = _by_hand(sloshy.scenes.build(spec)[0], 400 * 5e-4)
        assert row["status"] == "ok" and row["steps"] == by_hand.steps
        assert row["kinetic_energy"] == by_hand.kinetic_energy()
        finals.append(by_hand.positions.astype(np.float32))
    sweep.write_text(sweep.read_text() + "\n[dataset]\nsplits = {train = 1.0}\nevery = 100\n")
    out, _, _ = make_dataset(sweep, tmp_path / "ds", processes=False, progress=False)
    with h5py.File(out / "train.h5") as f:
        last = [g["position"][-1, : len(finals[0])] for g in f.values()]
    assert len(last) == 2
    matched = [[np.array_equal(a, b) for b in finals] for a in last]
    assert sorted(m.index(True) for m in matched) == [0, 1], matched
