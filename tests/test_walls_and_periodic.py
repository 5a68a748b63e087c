"""Walls with a velocity, moving walls, free slip, periodic axes and the ramped body force."""

from __future__ import annotations

import numpy as np
import pytest

import sloshy
from conftest import assert_same_state, snapshot


def _free(**kw) -> sloshy.SphWorld:
    kw.setdefault("gravity", (0.0, 0.0))
    kw.setdefault("sound_speed", 10.0)
    return sloshy.SphWorld(**kw)


def test_moving_wall_moves_at_its_velocity_and_resting_wall_stays():
    w = _free(h=0.1, viscosity=0.0)
    wall = sloshy.sample_lattice((0.0, 0.0), (1.0, 0.2), 0.1)
    w.add_boundary(wall, velocity=(0.5, -0.25), moving=True)
    w.add_boundary(wall + [0.0, 5.0], velocity=(1.0, 0.0))  # stays in place
    w.step(40)
    b = w.boundary_positions
    n = len(wall)
    np.testing.assert_allclose(b[:n], wall + 40 * w.dt * np.array([0.5, -0.25]), atol=1e-12)
    np.testing.assert_array_equal(b[n:], wall + [0.0, 5.0])
    np.testing.assert_array_equal(w.boundary_velocities[:n], np.tile([0.5, -0.25], (n, 1)))


def test_set_boundary_velocity_changes_the_chosen_walls_only():
    w = _free(h=0.1)
    w.add_boundary(sloshy.sample_lattice((0.0, 0.0), (1.0, 0.2), 0.1), moving=True)
    w.set_boundary_velocity((2.0, 0.0), indices=[0, 3])
    v = w.boundary_velocities
    assert v[0, 0] == 2.0 and v[3, 0] == 2.0 and v[1, 0] == 0.0
    x0 = w.boundary_positions
    w.step(10)
    moved = np.abs(w.boundary_positions - x0).max(axis=1) > 0
    assert set(np.flatnonzero(moved)) == {0, 3}
    before = snapshot(w)
    with pytest.raises(ValueError, match="^indices: 99 is not a boundary particle"):
        w.set_boundary_velocity((1.0, 0.0), indices=[1, 99])
    with pytest.raises(ValueError, match="^velocity:"):
        w.set_boundary_velocity((np.nan, 0.0))
    assert_same_state(before, snapshot(w))


def _couette(slip: str, model: str) -> np.ndarray:
    dx, n = 0.1, 10
    w = _free(h=0.13, spacing=dx, rest_density=1.0, viscosity=1.0, dt=1e-3,
              domain=(0.0, -0.3, 1.0, 1.3), periodic=(True, False), wall_model=model,
              wall_slip=slip, clamp_pressure=False)  # fmt: skip
    xs = (np.arange(10) + 0.5) * dx
    w.add_boundary(np.stack(np.meshgrid(xs, -(np.arange(3) + 0.5) * dx), -1).reshape(-1, 2))
    top = np.stack(np.meshgrid(xs, 1.0 + (np.arange(3) + 0.5) * dx), -1).reshape(-1, 2)
    w.add_boundary(top, velocity=(1.0, 0.0))
    w.add_fluid(np.stack(np.meshgrid(xs, (np.arange(n) + 0.5) * dx), -1).reshape(-1, 2))
    w.step(300)
    return w.velocities


@pytest.mark.parametrize("model", ["summation", "adami"])
def test_free_slip_walls_exert_no_shear(model):
    # a sliding lid drags the fluid with no-slip walls, not at all with free-slip ones
    assert np.abs(_couette("free-slip", model)[:, 0]).max() < 1e-9
    assert _couette("no-slip", model)[:, 0].max() > 0.3


def test_periodic_particles_wrap_and_interact_across_the_seam():
    w = _free(h=0.1, viscosity=0.0, domain=(0.0, 0.0, 1.0, 1.0), periodic=(True, True))
    # inserted on the upper edge: wrapped to the lower one
    w.add_fluid([[1.0, 0.5], [0.5, 0.5]], [[0.0, 0.0], [3.0, -2.0]])
    assert w.positions[0, 0] == 0.0
    w.step(2000)  # the second particle crosses both seams several times
    x = w.positions
    assert ((x >= 0.0) & (x < 1.0)).all()
    # two particles on either side of the seam are neighbours
    v = _free(h=0.1, domain=(0.0, 0.0, 1.0, 1.0), periodic=(True, False))
    v.add_fluid([[0.02, 0.5], [0.98, 0.5]])
    np.testing.assert_array_equal(v.neighbor_pairs(), [[0, 1], [1, 0]])
    # and they repel each other through it (unclamped pressure of a compressed pair)
    u = _free(
        h=0.1, domain=(0.0, 0.0, 1.0, 1.0), periodic=(True, False), viscosity=0.0, preflight="off"
    )
    u.add_fluid([[0.005, 0.5], [0.995, 0.5]] + [[0.005 + 0.001 * k, 0.5] for k in range(1, 8)])
    u.step(1)
    assert u.velocities[1, 0] < 0  # pushed left, away from the others across the seam


def test_ramped_body_force_matches_the_discrete_sum():
    # a lone particle: v_n = dt sum_k f min(1, t_k / T), t_k = k dt, k = 0 .. n-1
    w = _free(h=0.1, viscosity=0.0, body_force=(0.0, 2.0), ramp_time=0.05, dt=1e-3)
    w.add_fluid([[0.0, 0.0]])
    w.step(100)
    t = np.arange(100) * 1e-3
    assert w.velocities[0, 1] == pytest.approx(1e-3 * np.sum(2.0 * np.minimum(1, t / 0.05)))
    assert w.body_force == (0.0, 2.0) and w.ramp_time == 0.05


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"periodic": (True, False)}, "periodic"),
        ({"periodic": (True, False), "domain": (0, 0, 1.0, 5)}, "periodic"),
        ({"periodic": "x"}, "periodic"),
        ({"wall_model": "ghost"}, "wall_model"),
        ({"wall_slip": "partial"}, "wall_slip"),
        ({"body_force": (1.0, np.inf)}, "body_force"),
        ({"ramp_time": -1.0}, "ramp_time"),
        ({"particle_shifting": -1.0}, "particle_shifting"),
        ({"background_pressure": np.nan}, "background_pressure"),
    ],
)
def test_bad_new_parameters_are_named(kwargs, name):
    with pytest.raises((ValueError, TypeError), match=f"^{name}:"):
        sloshy.SphWorld(**kwargs)
