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
