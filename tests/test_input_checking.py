"""Rejected input raises ValueError or TypeError naming the argument, and leaves the world
exactly as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sloshy
from conftest import assert_same_state, examples, snapshot


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"h": 0.0}, "h"),
        ({"h": -1.0}, "h"),
        ({"h": math.nan}, "h"),
        ({"dt": 0.0}, "dt"),
        ({"dt": math.inf}, "dt"),
        ({"rest_density": 0.0}, "rest_density"),
        ({"rest_density": -5.0}, "rest_density"),
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": -0.1}, "spacing"),
        ({"viscosity": -1e-3}, "viscosity"),
        ({"gamma": 0.0}, "gamma"),
        ({"sound_speed": 0.0}, "sound_speed"),
        ({"gravity": (0.0, 0.0)}, "sound_speed"),
        ({"gravity": (math.nan, 0.0)}, "gravity"),
        ({"gravity": (1.0, 2.0, 3.0)}, "gravity"),
        ({"eta": 0.0}, "eta"),
        ({"precision": "f16"}, "precision"),
        ({"viscosity_form": "morris"}, "viscosity_form"),
        ({"domain": (0, 0, 1)}, "domain"),
        ({"domain": (1, 0, 0, 1)}, "domain"),
        ({"domain": (0, 0, math.inf, 1)}, "domain"),
        ({"threads": 0}, "threads"),
        ({"neighbor_skin": -0.1}, "neighbor_skin"),
        ({"neighbor_skin": 2.5}, "neighbor_skin"),
        ({"neighbor_skin": math.nan}, "neighbor_skin"),
        ({"threads": 2**64}, "threads"),
        ({"sound_speed": 1e30, "precision": "f32"}, "sound_speed"),
    ],
)
def test_bad_parameters_raise_value_error_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        sloshy.SphWorld(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"h": "big"}, "h"), ({"gravity": "down"}, "gravity"), ({"precision": 64}, "precision")],
)
def test_wrong_parameter_types_raise_type_error_naming_them(kwargs, name):
    with pytest.raises(TypeError, match=name):
        sloshy.SphWorld(**kwargs)


def _world() -> sloshy.SphWorld:
    w = sloshy.SphWorld(domain=(0.0, 0.0, 10.0, 10.0))
    w.add_boundary([[0.25, 0.25], [0.75, 0.25], [1.25, 0.25]])
    w.add_fluid([[1.0, 1.0], [1.5, 1.0], [1.0, 1.5]], [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]])
    w.step(3)
    return w


BAD_POSITIONS = [
    ([[1.0, 1.0, 1.0]], ValueError, "positions: must have shape"),
    ([1.0, 1.0], ValueError, "positions: must have shape"),
    ([[[1.0, 1.0]]], ValueError, "positions: must have shape"),
    ([[1.0, 1.0], [1.0]], ValueError, "positions"),
    ([["a", "b"]], TypeError, "positions: must be real numbers"),
    ([[True, False]], TypeError, "positions: must be real numbers"),
    (np.array([[1 + 1j, 2]]), TypeError, "positions: must be real numbers"),
    ([[1.0, math.nan]], ValueError, "positions: row 0 is not finite"),
    ([[2.0, 2.0], [math.inf, 1.0]], ValueError, "positions: row 1 is not finite"),
    ([[2.0, 2.0], [11.0, 1.0]], ValueError, "positions: row 1 .* outside the domain"),
    ([[-0.1, 5.0]], ValueError, "positions: row 0 .* outside the domain"),
    (None, TypeError, "positions: must be real numbers"),
]


@pytest.mark.parametrize(("positions", "error", "message"), BAD_POSITIONS)
def test_bad_fluid_positions_are_rejected_and_change_nothing(positions, error, message):
    w = _world()
    before = snapshot(w)
    with pytest.raises(error, match=message):
        w.add_fluid(positions)
    assert_same_state(before, snapshot(w))


def test_bad_velocities_are_rejected_and_change_nothing():
    w = _world()
    before = snapshot(w)
    with pytest.raises(ValueError, match="velocities: has 1 rows but positions has 2"):
        w.add_fluid([[2.0, 2.0], [3.0, 3.0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="velocities: row 0 is not finite"):
        w.add_fluid([[2.0, 2.0]], [[math.nan, 0.0]])
    with pytest.raises(ValueError, match="velocities: must have shape"):
        w.add_fluid([[2.0, 2.0]], [[0.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="velocities"):
        w.add_fluid([[2.0, 2.0]], [["x", "y"]])
    assert_same_state(before, snapshot(w))


def test_bad_boundary_positions_are_rejected_and_change_nothing():
    w = _world()
    before = snapshot(w)
    with pytest.raises(ValueError, match="positions: row 1 is not finite"):
        w.add_boundary([[0.25, 0.75], [math.nan, 0.0]])
    with pytest.raises(ValueError, match="positions: must have shape"):
        w.add_boundary([[0.25, 0.75, 1.0]])
    assert_same_state(before, snapshot(w))


def test_bad_step_and_dt_are_rejected_and_change_nothing():
    w = _world()
    before = snapshot(w)
    with pytest.raises(ValueError, match="n: must be from 0 to"):
        w.step(-1)
    with pytest.raises(ValueError, match="n: must be from 0 to"):
        w.step(2**64)
    with pytest.raises(TypeError, match="n: must be an integer"):
        w.step(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt: must be positive"):
        w.dt = 0.0
    with pytest.raises(ValueError, match="dt: must be positive"):
        w.dt = math.nan
    assert_same_state(before, snapshot(w))


def test_other_dtypes_are_converted():
    w = sloshy.SphWorld()
    w.add_fluid(np.array([[1, 2]], dtype=np.int32))
    w.add_fluid(np.array([[0.5, 0.25]], dtype=np.float32))
    w.add_fluid(((3, 4),))
    np.testing.assert_array_equal(w.positions, [[1, 2], [0.5, 0.25], [3, 4]])
    w.add_fluid(np.zeros((0, 2)))
    w.add_fluid([])
    assert w.n_fluid == 3


@settings(max_examples=examples(40))
@given(
    n=st.integers(1, 6),
    row=st.integers(0, 5),
    col=st.integers(0, 1),
    bad=st.sampled_from([math.nan, math.inf, -math.inf, 10.5, -3.0, 1e300]),
    kind=st.sampled_from(["fluid", "boundary", "velocity"]),
)
def test_any_rejected_row_changes_nothing(n, row, col, bad, kind):
    w = _world()
    before = snapshot(w)
    pts = np.full((n, 2), 5.0) + np.arange(n)[:, None] * 0.1
    vel = np.zeros((n, 2))
    row = row % n
    target = vel if kind == "velocity" else pts
    target[row, col] = bad
    rejected = not math.isfinite(bad) or (kind == "fluid" and not 0 <= bad <= 10)
    try:
        if kind == "boundary":
            w.add_boundary(pts)
        else:
            w.add_fluid(pts, vel)
    except ValueError as e:
        assert rejected
        assert str(e).startswith("velocities:" if kind == "velocity" else "positions:")
        assert f"row {row}" in str(e)
        assert_same_state(before, snapshot(w))
    else:
        assert not rejected
