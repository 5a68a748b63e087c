"""Surface tension (Akinci, Akinci & Teschner 2013: cohesion and curvature minimisation
between fluid particles), issue #14 item 4: a square drop relaxes towards a circle, momentum
is conserved to round-off (both terms are pairwise antisymmetric), the result does not
depend on the thread count, it costs nothing when off, and worlds with walls, where it is not
checked (no adhesion; an internal pressure of its own), are refused before the first step.

Shape measure: the spread (standard deviation over mean) of the outermost particle's
distance from the centre in 24 angular sectors. A square of side a has 0.13 (measured on its
lattice); a disc sampled by particles dx apart has about dx / (2 R) / sqrt(3) = 0.026 at
R = 0.11, dx = 0.01 (the outermost particle of a sector lies anywhere within half a spacing
of the edge), so 0.05 leaves room for the drop's remaining oscillation and no more.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sloshy
from conftest import examples, jittered_block, steps_until_split
from sloshy import scenes

DX = 0.01


def drop(side: float = 0.2, gamma: float = 1.0, **kw) -> sloshy.SphWorld:
    """A square of fluid at rest in zero gravity, no walls."""
    kw = {"sound_speed": 10.0, "time_step": "adaptive", "dt": 1e-3, "viscosity": 5e-3} | kw
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, 0.0), surface_tension=gamma, **kw)
    w.add_fluid(sloshy.sample_lattice((-side / 2, -side / 2), (side, side), DX))
    return w


def spread(w: sloshy.SphWorld, sectors: int = 24) -> float:
    x = w.positions - w.positions.mean(axis=0)
    r = np.hypot(x[:, 0], x[:, 1])
    sector = np.floor((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (2 * math.pi) * sectors)
    outer = np.array([r[sector == k].max() for k in range(sectors)])
    return float(outer.std() / outer.mean())


def test_a_square_drop_relaxes_towards_a_circle():
    w = drop()
    assert spread(w) > 0.12
    late = []
    for t in np.linspace(0.6, 1.0, 5):
        w.step_until(t)
        late.append(spread(w))
    assert max(late) < 0.05, late
    # without surface tension the square only spreads under its own pressure: still square
    plain = drop(gamma=0.0)
    plain.step_until(1.0)
    assert spread(plain) > 0.08


def test_momentum_is_conserved_to_round_off():
    """A drop with random velocities (net momentum p0), no walls, no gravity, no viscosity:
    the momentum stays p0 to round-off over 300 steps."""
    pts = sloshy.sample_lattice((-0.1, -0.1), (0.2, 0.2), DX)
    v = np.random.default_rng(3).normal(0.0, 0.05, size=pts.shape)
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, 0.0), surface_tension=1.0, sound_speed=10.0,
                        dt=2e-4, viscosity=0.0)  # fmt: skip
    w.add_fluid(pts, v)
    p0 = w.linear_momentum()
    scale = w.mass * w.n_fluid * 0.05
    w.step(300)
    np.testing.assert_allclose(w.linear_momentum(), p0, atol=1e-12 * scale)
    assert w.kinetic_energy() > 0


def test_the_thread_count_does_not_change_a_bit():
    """A drop large enough that the passes split (checked on the force pass)."""
    big = dict(side=1.0, time_step="fixed", dt=2e-4)
    b = drop(threads=3, **big)
    workers = steps_until_split(b, 5, 50)
    assert max(workers) >= 2, workers
    a = drop(threads=1, **big)
    a.step(len(workers))
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)


def test_describe_says_whether_it_is_on():
    """(Off, the step runs no pass of it: every solver x kernel x wall model's results are
    the bitwise digests recorded before it existed, tests/digests.rs.)"""
    assert "surface tension off" in drop(gamma=0.0).describe()
    assert "surface tension gamma = 1 (Akinci et al. 2013" in drop().describe()


@pytest.mark.parametrize(
    ("value", "error"), [(-1.0, ValueError), (float("nan"), ValueError), ("x", TypeError)]
)
def test_a_bad_coefficient_is_named(value, error):
    with pytest.raises(error, match="surface_tension"):
        sloshy.SphWorld(surface_tension=value)


@pytest.mark.parametrize("name", [*scenes.BUILTIN, *scenes.scene_files()])
def test_every_built_in_scene_refuses_it_with_the_reason(name):
    """Every built-in scene has walls, where the model is not checked: refused before the
    first step (a PreflightError under preflight="error"), naming the reason."""
    with pytest.raises(sloshy.PreflightError, match="surface_tension_walls: .* no adhesion"):
        if name in scenes.BUILTIN:
            w = scenes.BUILTIN[name][0](surface_tension=1.0, preflight="error")
        else:
            spec, _ = scenes.read_toml(scenes.scene_files()[name])
            spec["world"] |= {"surface_tension": 1.0, "preflight": "error"}
            w, _ = scenes.build(spec, None, name)
        w.step()


def test_a_checkpoint_keeps_it_and_resumes_bitwise(tmp_path):
    w = drop()
    w.step(40)
    resumed = sloshy.SphWorld.load(w.save(tmp_path / "ck.npz"))
    assert resumed.surface_tension == 1.0
    for world in (w, resumed):
        world.step(40)
    np.testing.assert_array_equal(resumed.positions, w.positions)


def _inner_pressure(side: float) -> float:
    """The mean pressure inside half the radius of a relaxed drop, over t = 0.75-1.5."""
    w = drop(side=side)
    radius = math.sqrt(w.n_fluid / math.pi) * DX
    samples = []
    for t in np.linspace(0.75, 1.5, 40):
        w.step_until(t)
        x = w.positions - w.positions.mean(axis=0)
        samples.append(w.pressures[np.hypot(x[:, 0], x[:, 1]) < 0.5 * radius].mean())
    return float(np.mean(samples))


def test_its_inner_pressure_is_not_laplaces():
    """What the pre-flight finding says of the model: a drop twice as wide has about the same
    inner pressure (Laplace's sigma / R would halve it). Measured 1,075 and 1,016 Pa; the
    bounds 1 / 1.5 and 1.5 on their ratio (the upper halfway to Laplace's 2) lie far outside
    the larger drop's noise (its mean over 40 samples is known to about 50 Pa)."""
    small, large = _inner_pressure(0.2), _inner_pressure(0.4)
    assert small > 0 and large > 0
    assert 1 / 1.5 < small / large < 1.5, (small, large)


@settings(max_examples=examples(15), deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    nx=st.integers(3, 30),
    ny=st.integers(3, 30),
    jitter=st.floats(0.0, 0.3),
    gamma=st.floats(0.01, 5.0),
    precision=st.sampled_from(["f64", "f32"]),
    solver=st.sampled_from(["wcsph", "delta_sph", "dfsph"]),
)
def test_property_momentum_is_conserved(seed, nx, ny, jitter, gamma, precision, solver):
    """Any jittered block with random velocities, any coefficient, precision and solver: the
    surface tension adds no net force, so the momentum stays where it started to the
    precision's round-off, relative to the momentum scale n m0 |v| of the start (f32: 1e-5,
    about 100 of its epsilons, for the sums of a few hundred pair terms of either sign)."""
    rng = np.random.default_rng(seed)
    pts = jittered_block(rng, nx, ny, DX, jitter)
    v = rng.normal(0.0, 0.02, size=pts.shape)
    w = sloshy.SphWorld(spacing=DX, gravity=(0.0, 0.0), surface_tension=gamma, sound_speed=10.0,
                        dt=1e-4, viscosity=0.0, precision=precision, solver=solver,
                        preflight="off")  # fmt: skip
    w.add_fluid(pts, v)
    p0 = w.linear_momentum()
    w.step(10)
    eps = 1e-12 if precision == "f64" else 1e-5
    np.testing.assert_allclose(w.linear_momentum(), p0, atol=eps * w.mass * w.n_fluid * 0.02)


def test_a_scene_file_takes_it(tmp_path):
    """From a scene file: a free drop (no walls) with surface_tension in [world]."""
    path = tmp_path / "drop.toml"
    path.write_text(
        "[world]\nspacing = 0.01\ngravity = [0, 0]\nsound_speed = 10.0\n"
        'time_step = "adaptive"\ndt = 1e-3\nviscosity = 5e-3\nsurface_tension = 1.0\n'
        'preflight = "error"\n\n[[fluid]]\nlower = [-0.1, -0.1]\nsize = [0.2, 0.2]\n'
    )
    w, _ = scenes.load(path)
    assert w.surface_tension == 1.0
    w.step_until(0.8)
    assert spread(w) < 0.05
