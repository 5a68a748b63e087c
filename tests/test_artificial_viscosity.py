"""Monaghan's (1992) artificial viscosity, viscosity_model="artificial": the pair term against
the formula, nothing for receding pairs, momentum conserved, refused where there is no sound
speed, and in the built-in scenes: the tank at rest and the dam-break front against Martin &
Moyce at least as close as with the laminar viscosity."""

from __future__ import annotations

import numpy as np
import pytest
from test_scene_options import _refused, assert_at_rest, dam_break_front_error, run_tank

import sloshy
from sloshy import scenes

H = 0.5


def _cubic_dw_dr(r: float, h: float) -> float:
    """dW/dr of the 2D cubic spline (sigma = 10 / (7 pi h^2)), independent of the core."""
    q, sigma = r / h, 10.0 / (7.0 * np.pi * h * h)
    if q < 1:
        return sigma / h * (-3.0 * q + 2.25 * q * q)
    return -0.75 * sigma / h * (2.0 - q) ** 2 if q < 2 else 0.0


def _pair(u: float, alpha: float) -> sloshy.SphWorld:
    """Two fluid particles 0.6 h apart on x moving at -u and +u (approaching for u < 0), no
    gravity: their densities are below rho0, so the clamped pressure is 0 and only the
    artificial term acts."""
    w = sloshy.SphWorld(h=H, gravity=(0.0, 0.0), sound_speed=10.0, viscosity_model="artificial",
                        artificial_viscosity=alpha, preflight="off")  # fmt: skip
    w.add_fluid([[0.0, 0.0], [0.6 * H, 0.0]], [[-u, 0.0], [u, 0.0]])
    return w


def test_an_approaching_pair_feels_monaghans_term():
    u, alpha, c0, r = -0.4, 0.5, 10.0, 0.6 * H
    w = _pair(u, alpha)
    rho = w.densities  # each: m (W(0) + W(r)), at the step's start
    assert (w.pressures == 0).all()
    w.step()
    # Pi = -alpha c0 h mu / rho_ij, mu = v_ij . x_ij / (r^2 + 0.01 h^2); a_0 = -m Pi dW/dr x_01/r
    v01, x01 = -u - u, -r  # v_0 - v_1 = -2u along x, x_0 - x_1 = -r
    mu = v01 * x01 / (r * r + 0.01 * H * H)
    assert mu < 0  # approaching
    pi = -alpha * c0 * H * mu / (0.5 * (rho[0] + rho[1]))
    a0 = -w.mass * pi * _cubic_dw_dr(r, H) * x01 / r
    dv = w.velocities[0, 0] - (-u)
    assert dv == pytest.approx(a0 * w.dt, rel=1e-12)
    assert dv < 0  # particle 0 (moving +x towards 1) is slowed
    assert w.velocities[1, 0] - u == pytest.approx(-dv, rel=1e-12)  # equal and opposite


def test_a_receding_pair_feels_nothing():
    a, b = _pair(0.4, 0.5), _pair(0.4, 0.0)
    a.step(5)
    b.step(5)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    assert (a.velocities == [[-0.4, 0.0], [0.4, 0.0]]).all()


def test_momentum_is_conserved_in_a_periodic_box():
    rng = np.random.default_rng(7)
    w = sloshy.SphWorld(h=H, gravity=(0.0, 0.0), sound_speed=20.0, viscosity_model="artificial",
                        artificial_viscosity=0.1, periodic=(True, True),
                        domain=(0.0, 0.0, 8.0, 8.0), preflight="off")  # fmt: skip
    x = sloshy.sample_lattice((0.0, 0.0), (8.0, 8.0), H)
    w.add_fluid(x + rng.uniform(-0.1, 0.1, x.shape) * H, rng.normal(0.0, 1.0, x.shape))
    p0 = w.velocities.sum(axis=0)
    ke0 = w.kinetic_energy()
    w.step(200)
    np.testing.assert_allclose(w.velocities.sum(axis=0), p0, rtol=0, atol=1e-10 * len(x))
    assert w.kinetic_energy() < ke0  # it only dissipates (the pressure exchanges energy)


def test_it_needs_a_sound_speed_and_checks_alpha():
    with pytest.raises(ValueError, match="viscosity_model: artificial viscosity scales with a"):
        sloshy.SphWorld(solver="dfsph", viscosity_model="artificial")
    with pytest.raises(ValueError, match=r"artificial_viscosity: must be in \[0, 1\], got 2"):
        sloshy.SphWorld(viscosity_model="artificial", artificial_viscosity=2.0)
    with pytest.raises(ValueError, match="viscosity_model: must be .laminar. or .artificial."):
        sloshy.SphWorld(viscosity_model="turbulent")


def test_describe_parameters_and_the_time_step_know_it():
    w = scenes.dam_break(viscosity_model="artificial", artificial_viscosity=0.05)
    assert "viscosity artificial (Monaghan 1992), alpha = 0.05" in w.describe()
    p = w.parameters()
    assert (p["viscosity_model"], p["artificial_viscosity"]) == ("artificial", 0.05)
    assert w.viscosity_model == "artificial" and w.artificial_viscosity == 0.05
    # the viscous limit takes its kinematic viscosity alpha h c0 / 8 (2D; Monaghan 2005)
    nu = 0.05 * H * w.sound_speed / 8
    assert w.step_limits()["viscous"][0] == pytest.approx(0.125 * H * H / nu)


@pytest.mark.parametrize("wall", ["summation", "adami"])
@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
def test_the_dam_break_front_is_as_close_as_with_laminar_viscosity(solver, wall):
    """The built-in dam break at its defaults against Martin & Moyce (1952): within the
    scene's tolerance (0.25 a, tests/test_scene_options.py) and no further off than the
    laminar default (measured: 0.117 against 0.221 with WCSPH and summation walls)."""
    kw = {"solver": solver, "wall_model": wall}
    artificial = dam_break_front_error(scenes.dam_break(viscosity_model="artificial", **kw))
    laminar = dam_break_front_error(scenes.dam_break(**kw))
    assert artificial <= 0.25 and artificial <= laminar, (artificial, laminar)


@pytest.mark.slow
@pytest.mark.parametrize("wall", ["summation", "adami"])
@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
def test_the_tank_is_at_rest_or_refused(solver, wall):
    """The built-in tank with artificial viscosity: refused before the first step (the tank's
    own refusals, naming what holds it) or at rest with the hydrostatic pressure (20 s)."""
    kw = {"solver": solver, "wall_model": wall, "viscosity_model": "artificial"}
    why = _refused(lambda: scenes.BUILTIN["hydrostatic"][0](**kw))
    if why is not None:
        assert "use " in why, why
        return
    assert_at_rest(*run_tank(scenes.BUILTIN["hydrostatic"][0](**kw)))
