"""Numerical blow-up is detected and reported; the world keeps its last finite state."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import sloshy
from conftest import assert_same_state, snapshot
from sloshy import scenes


def test_too_large_dt_raises_divergence_error_and_keeps_the_last_finite_state():
    w = scenes.dam_break(
        res_x=16, res_y=12, fluid_width=6, fluid_height=6, dt=0.02, preflight="off"
    )
    last = snapshot(w)
    with pytest.raises(sloshy.DivergenceError) as info:
        for _ in range(1000):
            w.step()
            last = snapshot(w)
    e = info.value
    assert e.step == last["steps"] + 1 and w.steps == last["steps"]
    assert 0 <= e.particle < w.n_fluid
    assert e.reason in ("got a non-finite velocity", "got a non-finite position", "left the domain")
    assert f"step {e.step}" in str(e) and f"particle {e.particle}" in str(e)
    assert_same_state(last, snapshot(w))  # positions, velocities, densities, time: unchanged
    assert np.isfinite(w.positions).all() and np.isfinite(w.velocities).all()
    # stepping again fails again the same way, without corrupting anything
    with pytest.raises(sloshy.DivergenceError):
        w.step()
    assert_same_state(last, snapshot(w))


def test_step_n_stops_at_the_failed_step():
    a = scenes.dam_break(
        res_x=16, res_y=12, fluid_width=6, fluid_height=6, dt=0.02, preflight="off"
    )
    with pytest.raises(sloshy.DivergenceError) as info:
        a.step(10_000)
    assert a.steps == info.value.step - 1
    assert np.isfinite(a.positions).all()


def test_leaving_the_domain_is_reported_with_the_particle():
    w = sloshy.SphWorld(preflight="off", domain=(0, 0, 10, 10), viscosity=0.0)
    w.add_fluid([[5.0, 5.0], [5.0, 0.01], [9.0, 9.0]])
    with pytest.raises(sloshy.DivergenceError, match="fluid particle 1 left the domain") as info:
        w.step(100)
    assert info.value.particle == 1 and info.value.reason == "left the domain"
    assert 0 <= w.positions[1, 1] <= 10


@pytest.mark.parametrize(("precision", "c0"), [("f64", 1e151), ("f32", 1e16)])
def test_non_finite_state_is_caught(precision, c0):
    # Ten particles packed 1e-3 apart compress to rho = 4.5 rho0; with this sound speed the
    # Tait pressure overflows to infinity, and so does the force.
    w = sloshy.SphWorld(preflight="off", sound_speed=c0, precision=precision)
    x = 1.0 + 1e-3 * np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    w.add_fluid(x)
    assert np.isinf(w.pressures).any()
    with pytest.raises(sloshy.DivergenceError, match="got a non-finite velocity") as info:
        w.step()
    assert w.steps == 0 and info.value.step == 1
    np.testing.assert_array_equal(w.positions, x.astype(precision.replace("f", "float")))


def test_divergence_error_pickles_with_its_attributes():
    w = sloshy.SphWorld(preflight="off", domain=(0, 0, 10, 10), viscosity=0.0)
    w.add_fluid([[5.0, 0.01]])
    with pytest.raises(sloshy.DivergenceError) as info:
        w.step(100)
    e = pickle.loads(pickle.dumps(info.value))
    assert type(e) is sloshy.DivergenceError and str(e) == str(info.value)
    assert (e.step, e.particle, e.reason) == (info.value.step, 0, "left the domain")
    assert e.time == info.value.time
