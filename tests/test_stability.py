"""Stability: time steps across each solver's limit, extreme parameters and inputs, a long
resting run, the pre-flight checks and describe() (src/stability.rs, src/world.rs).

Most tests run a small dam break: a 24 x 16 tank (two wall layers, h = dx = 0.5) with an 8 x 8
column of fluid, U = sqrt(2 g H) = 12.5 the largest free-fall speed of its fluid. The
tolerances below are derived from the physics of that scene, not read off the solver.
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings

import numpy as np
import pytest

import sloshy
from conftest import assert_same_state, snapshot
from sloshy import scenes

G = 9.8
H = DX = 0.5  # the seed's smoothing length and spacing
LAYERS = 2  # wall layers of the scenes at h = dx (they cover the support radius 2h)
RES_X, RES_Y, FLUID_W, FLUID_H = 24.0, 16.0, 8.0, 8.0
U_FALL = math.sqrt(2 * G * FLUID_H)  # 12.5: the fastest free fall from the column's top
C0 = G / 0.01  # the default sound speed |g| / eta
SOLVERS = ["wcsph", "delta_sph", "dfsph"]
# Fixed steps for runs that are not about dt: under each solver's stability limit (the seed's
# 5e-4; 2.5e-4 under delta-SPH's Courant number 0.6; DFSPH, without a sound speed, at half its
# CFL estimate 0.4 h / U = 0.016).
DEMO_DT = {"wcsph": 5e-4, "delta_sph": 2.5e-4, "dfsph": 8e-3}
# Steps over which two runs that differ only in round-off are compared: round-off grows with
# the simulated time (the flow's sensitivity), and DFSPH's 16x longer step covers 0.26 s in
# 32 steps (its solves also stop at a tolerance, a discrete switch round-off can flip).
SAME_STEPS = {"wcsph": 64, "delta_sph": 64, "dfsph": 32}


def cubic_spline(r: np.ndarray, h: float) -> np.ndarray:
    """The 2D cubic spline (Monaghan 1992), written out independently of the solver."""
    q = r / h
    s = 10.0 / (7.0 * math.pi * h * h)
    return np.where(
        q < 1, s * (1 - 1.5 * q**2 + 0.75 * q**3), np.where(q < 2, s * 0.25 * (2 - q) ** 3, 0.0)
    )


def lattice_overdensity(h: float = H, dx: float = DX) -> float:
    """rho / rho0 - 1 inside a full square lattice with m0 = rho0 dx^2: the kernel's lattice-sum
    error (8.6e-4 for the cubic spline at h = dx), the compression a fluid at rest starts with."""
    k = np.arange(-5, 6)
    i, j = np.meshgrid(k, k)
    return float(dx * dx * cubic_spline(dx * np.hypot(i, j), h).sum() - 1.0)


EPS_LATTICE = lattice_overdensity()

# A run released from rest with viscous, no-slip walls can only lose mechanical energy
# KE + m g sum(y), apart from the elastic energy of compression, which a weakly compressible
# fluid starts with from the lattice overdensity: c0^2 eps^2 / (g H) of m g H N, 0.9 % at the
# seed's c0 (DFSPH stores none). A gain of 10 % of m g H N is an order of magnitude more: the
# scheme is creating energy, i.e. it is unstable even if no particle has left the tank yet.
ENERGY_SLACK = 0.10


def small_dam(**params) -> sloshy.SphWorld:
    params.setdefault("preflight", "off")
    return scenes.dam_break(
        res_x=RES_X, res_y=RES_Y, fluid_width=FLUID_W, fluid_height=FLUID_H, **params
    )


def cfl_estimate(solver: str, c0: float = C0, h: float = H) -> float:
    """The recommended CFL step 0.4 h / (c0 + U) with the flow speed U = sqrt(2 g H); DFSPH
    has no sound waves, so its signal speed is U alone."""
    speed = U_FALL if solver == "dfsph" else c0 + U_FALL
    return 0.4 * h / speed


def mechanical_energy(w: sloshy.SphWorld) -> float:
    return w.kinetic_energy() + w.mass * G * float(w.positions[:, 1].sum())


def energy_scale(w: sloshy.SphWorld, depth: float = FLUID_H) -> float:
    return w.mass * G * depth * w.n_fluid


def inside_walls(w: sloshy.SphWorld, layers: int = LAYERS) -> bool:
    """All fluid strictly inside the centre line of the innermost wall row of the world's tank
    (its domain, `layers` thick): a particle beyond it has gone into the wall."""
    x0, y0, x1, y1 = w.domain
    m = (layers - 0.5) * w.spacing
    x = w.positions
    return bool(
        ((x[:, 0] > x0 + m) & (x[:, 0] < x1 - m) & (x[:, 1] > y0 + m) & (x[:, 1] < y1 - m)).all()
    )


def min_wall_distance(w: sloshy.SphWorld) -> float:
    d = w.positions[:, None, :] - w.boundary_positions[None, :, :]
    return float(np.sqrt((d * d).sum(axis=-1)).min())


@dataclasses.dataclass
class Outcome:
    factor: float
    error: sloshy.DivergenceError | None
    energy_gain: float  # the largest (E - E0) / (m g H N) seen
    leaked: bool  # a fluid particle was seen inside a wall

    @property
    def stable(self) -> bool:
        return self.error is None and not self.leaked and self.energy_gain <= ENERGY_SLACK

    def __repr__(self) -> str:
        what = (
            "stable" if self.stable else type(self.error).__name__ if self.error else "unphysical"
        )
        return f"{self.factor}: {what} (energy gain {self.energy_gain:.3g})"


def run_fixed(w: sloshy.SphWorld, t_end: float, factor: float = 1.0, checks: int = 40) -> Outcome:
    """Steps a fixed-dt world to t_end, checking finiteness, walls and energy `checks` times.
    A DivergenceError ends the run: the world must then hold its last finite state."""
    e0, scale = mechanical_energy(w), energy_scale(w)
    total = max(1, round(t_end / w.dt))
    chunk = max(1, total // checks)
    gain, leaked, error = -math.inf, False, None
    try:
        while w.steps < total:
            w.step(min(chunk, total - w.steps))
            x = w.positions
            assert np.isfinite(x).all() and np.isfinite(w.velocities).all()
            leaked |= not inside_walls(w)
            gain = max(gain, (mechanical_energy(w) - e0) / scale)
    except sloshy.DivergenceError as e:
        error = e
        assert w.steps == e.step - 1  # nothing of the failed step was kept
        x = w.positions
        assert np.isfinite(x).all() and np.isfinite(w.velocities).all()
        x0, y0, x1, y1 = w.domain  # the scenes' domain is their tank
        assert ((x >= [x0, y0]) & (x <= [x1, y1])).all()
    return Outcome(factor, error, gain, leaked)


# --------------------------------------------------------------------------- 1. time steps

FACTORS = [0.5, 1.0, 2.0, 4.0, 8.0, 16.0]
SWEEP_END = 2.0  # s: the surge hits the far wall at ~0.8 s and runs back up the near one


@pytest.mark.parametrize("solver", SOLVERS)
def test_time_step_sweep_crosses_the_limit_once(solver):
    """dt = factor x the CFL estimate. Expected: the estimate (factor 1, its coefficient 0.4
    being the conservative published one) and below run stably; stability is lost at one
    factor and never regained; factor 8 fails for any explicit scheme: a sound wave (WCSPH,
    Courant number 3.2) or a particle (DFSPH, 3.2 h per step) then crosses more than the kernel
    support 2h in a step, so neighbours act on each other only after they have moved through
    one another. Failing runs raise DivergenceError (never NaN positions)."""
    outcomes = [
        run_fixed(small_dam(solver=solver, dt=f * cfl_estimate(solver)), SWEEP_END, f)
        for f in FACTORS
    ]
    stable = [o.stable for o in outcomes]
    assert stable == sorted(stable, reverse=True), outcomes  # monotone
    assert stable[0] and stable[1], outcomes
    assert all(o.error is not None for o in outcomes if o.factor >= 8), outcomes
    last_stable = max(o.factor for o in outcomes if o.stable)
    first_failing = min(o.factor for o in outcomes if not o.stable)
    # the measured limit lies between 1x and 8x the CFL estimate
    assert 1.0 <= last_stable < first_failing <= 8.0, outcomes


@pytest.mark.parametrize(("solver", "safety"), [*[(s, 1.0) for s in SOLVERS], ("dfsph", 0.5)])
def test_adaptive_step_takes_the_recommended_limit_and_stays_stable(solver, safety):
    """An adaptive step with a cap far above any limit (dt = 1) is dt_safety times the smallest
    recommended limit of the state it starts from; step_limits() computes those from the same
    state (a force pass), so the two agree to round-off, and the run is stable."""
    w = small_dam(solver=solver, time_step="adaptive", dt=1.0, dt_safety=safety)
    e0, scale = mechanical_energy(w), energy_scale(w)
    while w.time < 1.5:
        limits = w.step_limits()
        w.step()
        expected = min(safety * limits["recommended_dt"], 1.0)
        assert abs(w.last_dt - expected) <= 1e-12 * expected, (w.steps, w.last_dt, limits)
        if w.steps % 50 == 0:
            assert np.isfinite(w.positions).all() and inside_walls(w)
            assert mechanical_energy(w) - e0 <= ENERGY_SLACK * scale
    assert np.isfinite(w.positions).all() and inside_walls(w)


def test_dfsph_is_stable_at_a_small_dt():
    """The default dt, 5e-4, is 1/32 of DFSPH's CFL estimate: a smaller step must be at least
    as stable as the estimate itself, with no energy created (an earlier DFSPH gained several
    times the potential energy in 0.2 s here: its density solve's velocity kick, of order
    error h / dt, grew as dt shrank)."""
    o = run_fixed(small_dam(solver="dfsph", dt=5e-4), 1.0, 1 / 32)
    assert o.stable, o


def test_step_until_reaches_a_frame_in_equal_steps():
    """An adaptive step_until ends each stretch in equal steps of at most the cap: a cap of
    0.0075 reaches t = 0.01 in two steps of 0.005, not 0.0075 and a remainder of 0.0025."""
    w = small_dam(solver="dfsph", time_step="adaptive", dt=0.0075)
    assert w.step_until(0.01) == 2
    assert w.last_dt == pytest.approx(0.005, rel=1e-12)
    assert w.time == pytest.approx(0.01, rel=1e-12)


@pytest.mark.parametrize("n", [144, 256, 400])
def test_dfsph_coarse_dam_break_with_frames_stays_in_the_tank(n):
    """SPlisHSPlasH's 2D dam break (a 1.5 m column in a 4 m tank; benches/time_to_result.py) at
    12, 16 and 20 particles per side, DFSPH with summation walls, the derived step cap, a frame
    every 0.01 s: at 16 per side, steps of 9.0e-3 each followed by a remainder of 1.0e-3 threw
    a particle out of the domain at t = 0.11 (a short step after a long one, which DFSPH's warm
    start handles worst); reaching each frame in equal steps keeps every particle in the tank
    and below twice the free-fall speed of the column, sqrt(2 g 1.5) = 5.4 m/s."""
    a, tank, g = 1.5, 4.0, 9.81
    dx = a / round(math.sqrt(n))
    m = 3 * dx
    tank = round(tank / dx) * dx
    w = sloshy.SphWorld(
        spacing=dx, gravity=(0.0, -g), solver="dfsph", wall_model="summation",
        time_step="adaptive", domain=(-m, -m, tank + m, tank + m),
    )  # fmt: skip
    w.add_boundary(sloshy.sample_box_walls((-m, -m), (tank + 2 * m, tank + 2 * m), dx, 3))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.0), (a, a), dx))
    top = 0.0
    while w.time < 0.5 - 1e-12:
        w.step_until(min(0.5, w.time + 0.01))
        x, v = w.positions, w.velocities
        assert (x > -0.5 * dx).all() and (x < tank + 0.5 * dx).all(), w.time
        top = max(top, float(np.linalg.norm(v, axis=1).max()))
    assert top < 2 * math.sqrt(2 * g * a), top


# --------------------------------------------------------------------------- 2. parameters


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
def test_stiffer_fluid_compresses_less(solver):
    """Tait: rho / rho0 - 1 ~ p / (rho0 c0^2), and the pressures of a dam break are of order
    rho0 U^2 / 2 (= rho0 g H, hydrostatic), so the compression is about (U / c0)^2 / 2: 0.02
    at c0 = 5 U (wall impacts may double it; allowed within 3x), 1.25e-5 at c0 = 200 U, far
    below the kernel's lattice error (EPS_LATTICE, 8.6e-4), which is then what is left. Both
    runs use the adaptive step and must stay stable."""
    worst = {}
    for ratio in (5, 200):
        w = small_dam(solver=solver, sound_speed=ratio * U_FALL, time_step="adaptive", dt=1.0)
        worst[ratio] = -math.inf
        for k in range(1, 26):
            w.step_until(0.02 * k)
            assert np.isfinite(w.positions).all() and inside_walls(w)
            worst[ratio] = max(worst[ratio], w.max_density_error())
    predicted = 0.5 / 5**2
    assert predicted / 3 <= worst[5] <= 3 * predicted, worst
    assert worst[200] < worst[5] / 10, worst
    assert worst[200] <= 2 * EPS_LATTICE, worst


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph"])
def test_stiffening_the_fluid_converges_to_the_incompressible_flow(solver):
    # Between Mach numbers 1/20 and 1/200 the flow at t = 0.02 s (before any impact) must agree
    # to O(Ma): the largest speed may not grow by half. (A strict xfail until the particle mass
    # was normalised to the lattice: with the seed's m0 = rho0 dx^2 the fluid starts at
    # rho0 (1 + 8.6e-4), an overpressure that launches the surface at ~1e-3 c0.)
    vmax = {}
    for ratio in (20, 200):
        w = small_dam(solver=solver, sound_speed=ratio * U_FALL, time_step="adaptive", dt=1.0)
        w.step_until(0.02)
        vmax[ratio] = float(np.linalg.norm(w.velocities, axis=1).max())
    assert vmax[200] <= 1.5 * vmax[20], vmax


VISCOUS_DT = 2e-4  # just under the recommended CFL step 0.4 h / c0 = 2.04e-4


@pytest.mark.parametrize("factor", [0.0, 1.0, 2.0, 8.0])
def test_viscosity_from_zero_across_the_viscous_limit(factor):
    """nu = factor x the viscous limit of the step used, 0.125 h^2 / dt. Inviscid (0), at the
    recommended limit (1) and at the forward-Euler diffusion bound nu dt / h^2 = 1/4 (2) the
    run stays finite and (viscosity only dissipates) gains no energy; at nu dt / h^2 = 1 (8)
    an explicit diffusion step amplifies the shortest modes and must fail."""
    nu = factor * 0.125 * H * H / VISCOUS_DT
    o = run_fixed(small_dam(viscosity=nu, dt=VISCOUS_DT), 0.5, factor)
    if factor <= 2:
        assert o.stable, o
    else:
        assert o.error is not None, o


@pytest.mark.parametrize("gamma", [1.0, 7.0])
def test_tait_exponent_1_and_7_both_run(gamma):
    w = small_dam(gamma=gamma, dt=VISCOUS_DT)
    o = run_fixed(w, 1.0)
    assert o.stable, o
    # the pressures are Tait's, p = rho0 c0^2 / gamma ((rho / rho0)^gamma - 1), clamped at 0
    b = 1000.0 * C0**2 / gamma
    expected = np.maximum(b * ((w.densities / 1000.0) ** gamma - 1.0), 0.0)
    np.testing.assert_allclose(w.pressures, expected, rtol=1e-9, atol=1e-9 * b)


def _scaled_density_run(rho0: float, solver: str, steps: int) -> sloshy.SphWorld:
    w = small_dam(solver=solver, rest_density=rho0, dt=DEMO_DT[solver])
    w.step(steps)
    return w


@pytest.mark.parametrize("solver", SOLVERS)
def test_rest_density_only_scales_pressure(solver):
    """m0, rho and p all scale with rho0, so the accelerations (m0 p / rho^2, m0 nu v / rho)
    do not depend on it. Scaling by a power of two is exact in binary floating point, so
    those runs agree bitwise; rho0 = 1e4 rounds differently (1e-16), and the flow amplifies
    that round-off (measured on this scene: 4e-14 after 64 steps with WCSPH and delta-SPH,
    2e-12 after 32 with DFSPH, then growing 30-100x per further 0.03 s resp. 0.13 s), so
    SAME_STEPS steps are compared to 1e-9, far from the O(1) error of a wrong scaling."""
    steps = SAME_STEPS[solver]
    ref = _scaled_density_run(1.0, solver, steps)
    for rho0 in (2.0**10, 2.0**-10):
        w = _scaled_density_run(rho0, solver, steps)
        np.testing.assert_array_equal(w.positions, ref.positions)
        np.testing.assert_array_equal(w.velocities, ref.velocities)
        np.testing.assert_array_equal(w.densities / rho0, ref.densities)
        np.testing.assert_array_equal(w.pressures / rho0, ref.pressures)
    w = _scaled_density_run(1e4, solver, steps)
    np.testing.assert_allclose(w.positions, ref.positions, rtol=0, atol=1e-9)


def _scaled_dam(length: float, solver: str) -> sloshy.SphWorld:
    """The small dam break at length scale L, gravity fixed: lengths x L, time x sqrt(L / g)
    (dt x sqrt(L)), so speeds x sqrt(L) (c0) and the Reynolds number is kept with
    nu x L^(3/2)."""
    return scenes.dam_break(
        res_x=RES_X * length,
        res_y=RES_Y * length,
        fluid_width=FLUID_W * length,
        fluid_height=FLUID_H * length,
        h=H * length,
        spacing=DX * length,
        sound_speed=C0 * math.sqrt(length),
        viscosity=0.08 * length**1.5,
        dt=DEMO_DT[solver] * math.sqrt(length),
        solver=solver,
        preflight="off",
    )


@pytest.mark.parametrize("solver", SOLVERS)
def test_dam_break_is_scale_invariant(solver):
    """positions / L after the same number of steps do not depend on L. For L a power of
    four every scaled input (sqrt(L) included) is exact, so the runs agree bitwise; 1e-4 and
    1e2 round their inputs (1e-16 relative), compared to 1e-9 after SAME_STEPS steps as in
    test_rest_density_only_scales_pressure. A hidden absolute length or time anywhere (a
    cut-off, a tolerance) would break this far above round-off."""
    steps = SAME_STEPS[solver]
    ref = _scaled_dam(1.0, solver)
    ref.step(steps)
    for length, exact in [(4.0**-6, True), (4.0**3, True), (1e-4, False), (1e2, False)]:
        w = _scaled_dam(length, solver)
        w.step(steps)
        assert w.time == pytest.approx(ref.time * math.sqrt(length), rel=1e-14)
        if exact:
            np.testing.assert_array_equal(w.positions / length, ref.positions)
        else:
            np.testing.assert_allclose(w.positions / length, ref.positions, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- 3. inputs


@pytest.mark.parametrize("time_step", ["fixed", "adaptive"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_empty_world_steps(solver, time_step):
    # default preflight: an empty world has nothing to warn about (warnings are errors here)
    w = sloshy.SphWorld(solver=solver, time_step=time_step)
    w.step(10)
    assert w.steps == 10 and w.time == pytest.approx(10 * w.last_dt) and w.time > 0
    assert w.kinetic_energy() == 0.0 and w.total_mass() == 0.0 and w.max_density_error() == 0.0
    assert w.positions.shape == (0, 2) and w.densities.shape == (0,)
    w.add_boundary(sloshy.sample_box_walls((0.0, 0.0), (4.0, 4.0), DX, LAYERS))
    t_end = w.time + 0.05  # (an adaptive cap derived from the scene: 10 steps may pass 0.05)
    w.step_until(t_end)
    assert w.time == pytest.approx(t_end) and w.kinetic_energy() == 0.0


@pytest.mark.parametrize("precision", ["f64", "f32"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_single_particle_follows_the_free_fall_recurrence_exactly(solver, precision):
    # A lone particle has no neighbours: no pressure, viscous or solver force, so symplectic
    # Euler v += g dt, x += v dt holds bitwise in the world's precision.
    w = sloshy.SphWorld(solver=solver, precision=precision, preflight="off")
    w.add_fluid([[1.0, 2.0]], [[0.5, 3.0]])
    w.step(1000)
    t = np.float64 if precision == "f64" else np.float32
    x, v, g, dt = np.array([1.0, 2.0], t), np.array([0.5, 3.0], t), np.array([0, -G], t), t(5e-4)
    for _ in range(1000):
        v = v + g * dt
        x = x + v * dt
    np.testing.assert_array_equal(w.positions[0], x)
    np.testing.assert_array_equal(w.velocities[0], v)
    assert w.time == 1000 * 5e-4  # the compensated clock: n dt rounded once


@pytest.mark.parametrize("clamp", [True, False])
@pytest.mark.parametrize("solver", SOLVERS)
def test_two_particles_collide_mirror_symmetrically(solver, clamp):
    # Two particles head-on, mirror images through the origin: their pair forces are exact
    # negatives (x_ij = -x_ji bitwise), so the mirror symmetry and zero momentum stay exact.
    w = sloshy.SphWorld(
        solver=solver, gravity=(0.0, 0.0), sound_speed=20.0, clamp_pressure=clamp, preflight="off"
    )
    w.add_fluid([[-0.6, 0.1], [0.6, -0.1]], [[2.0, 0.0], [-2.0, 0.0]])
    for _ in range(400):
        w.step()
        x, v = w.positions, w.velocities
        assert np.isfinite(x).all()
        np.testing.assert_array_equal(x[1], -x[0])
        np.testing.assert_array_equal(v[1], -v[0])
    np.testing.assert_array_equal(w.linear_momentum(), [0.0, 0.0])


@pytest.mark.parametrize("solver", SOLVERS)
def test_coincident_particles_are_reported_and_never_give_nan(solver):
    w = small_dam(solver=solver, dt=DEMO_DT[solver])
    n = w.n_fluid
    for i in (0, 37, n - 1):  # a corner, the interior, the free surface
        w.add_fluid([w.positions[i]])
    found = w.check()
    assert [c for c, _ in found] == ["coincident_particles"]
    assert "3 pair(s)" in found[0][1] and "never separate" in found[0][1]
    # with the checks on, the first step warns with that finding
    warn = small_dam(solver=solver, dt=DEMO_DT[solver], preflight="warn")
    warn.add_fluid([warn.positions[37]])
    with pytest.warns(sloshy.PreflightWarning, match="^coincident_particles: 1 pair"):
        warn.step()
    # stepped regardless: the pair stays together (the kernel gradient is zero at r = 0) or the
    # run ends in a DivergenceError; either way no NaN ever reaches the state
    try:
        for _ in range(20):
            w.step(25)
            assert np.isfinite(w.positions).all() and np.isfinite(w.densities).all()
    except sloshy.DivergenceError:
        pass
    assert np.isfinite(w.positions).all() and np.isfinite(w.velocities).all()


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_particles_on_cell_edges_find_exactly_their_neighbours(precision):
    """The grid's cells are the support radius 2h (times 1 + 1e-6) from the lowest point.
    Points on multiples of 2h, on the grid's own cell edges and one ulp either side: the
    neighbour pairs must be exactly the pairs closer than 2h (a pair at exactly 2h is not),
    computed in the world's precision."""
    t = np.float64 if precision == "f64" else np.float32
    r = 2 * H
    edges = [0.0, r, 2 * r, r * (1 + 1e-6), 2 * r * (1 + 1e-6)]
    coords = sorted(
        {
            float(c)
            for e in edges
            for c in (t(e), np.nextafter(t(e), t(-1)), np.nextafter(t(e), t(9)))
        }
    )
    coords = [c for c in coords if c >= 0.0]  # 0 stays the lowest point, the grid's origin
    pts = np.array([[a, b] for a in coords for b in coords[::3]], dtype=float)
    w = sloshy.SphWorld(h=H, precision=precision, preflight="off")
    w.add_fluid(pts)
    x = pts.astype(t)
    d = x[:, None, :] - x[None, :, :]
    d2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
    i, j = np.nonzero((d2 < t(r) * t(r)) & ~np.eye(len(x), dtype=bool))
    expected = set(zip(i.tolist(), j.tolist(), strict=True))
    assert {tuple(p) for p in w.neighbor_pairs().tolist()} == expected
    assert any(d2[a, b] == t(r) * t(r) for a in range(len(x)) for b in range(len(x)))
    try:  # points 1e-6 apart get huge forces: they may fly apart, but never to NaN
        w.step(5)
    except sloshy.DivergenceError:
        pass
    assert np.isfinite(w.positions).all()


@pytest.mark.parametrize(("precision", "offset"), [("f64", 0.0), ("f32", 0.0), ("f32", 1e6)])
def test_points_on_the_domain_edge_are_accepted(precision, offset):
    """The domain is the closed box: points on its edges (all four, and the corners) are
    accepted; a point one ulp (of the world's precision, after the shift to the f32 origin)
    outside is rejected with a ValueError naming "positions", and nothing is added."""
    lo, hi = offset, offset + 10.0
    w = sloshy.SphWorld(
        precision=precision,
        domain=(lo, lo, hi, hi),
        gravity=(0.0, 0.0),
        sound_speed=10.0,
        preflight="off",
    )
    edge = [[lo, lo + 5], [hi, lo + 5], [lo + 5, lo], [lo + 5, hi], [lo, lo], [hi, hi]]
    w.add_fluid(edge)
    np.testing.assert_array_equal(w.positions, edge)
    t = np.float64 if precision == "f64" else np.float32
    out = float(t(10.0) + np.spacing(t(10.0))) + offset  # one ulp beyond the upper edge
    for bad in ([out, lo + 5], [lo + 5, out]):
        with pytest.raises(ValueError, match="^positions: row 0 .* outside the domain"):
            w.add_fluid([bad])
    assert w.n_fluid == len(edge)
    # at rest, far apart and without gravity nothing moves them: they stay on the edge
    w.step(10)
    np.testing.assert_array_equal(w.positions, edge)
    # a particle on the floor under gravity leaves the domain on its first step
    g = sloshy.SphWorld(precision=precision, domain=(lo, lo, hi, hi), preflight="off")
    g.add_fluid([[lo + 5, lo]])
    with pytest.raises(sloshy.DivergenceError, match="left the domain"):
        g.step()
    assert g.steps == 0 and g.positions[0, 1] == lo


def _dam_at(offset: float, precision: str, solver: str = "wcsph") -> sloshy.SphWorld:
    o = np.array([offset, offset])
    w = sloshy.SphWorld(
        precision=precision,
        domain=(offset, offset, offset + RES_X, offset + RES_Y),
        solver=solver,
        dt=DEMO_DT[solver],
        preflight="off",
    )
    w.add_boundary(sloshy.sample_box_walls(tuple(o), (RES_X, RES_Y), DX, LAYERS))
    w.add_fluid(sloshy.sample_lattice(tuple(o + LAYERS * DX), (FLUID_W, FLUID_H), DX))
    return w


@pytest.mark.parametrize("solver", SOLVERS)
def test_f32_far_from_the_origin_keeps_the_dynamics(solver):
    """The dam break translated by (1e6, 1e6). The lattice is on multiples of 0.25, so the
    translated inputs are exact; an f32 world stores positions relative to the domain's lower
    corner, so its local coordinates, and hence its whole run, are bitwise those of the
    untranslated f32 world (absolute f32 coordinates at 1e6 would resolve only 0.0625 =
    dx / 8)."""
    a, b = _dam_at(0.0, "f32", solver), _dam_at(1e6, "f32", solver)
    np.testing.assert_array_equal(b.positions - 1e6, a.positions)
    a.step(200)
    b.step(200)
    np.testing.assert_array_equal(b.positions - 1e6, a.positions)
    np.testing.assert_array_equal(b.velocities, a.velocities)


def test_far_from_the_origin_matches_the_untranslated_run():
    """f64 keeps absolute coordinates: at 1e6 they round at 1.2e-10 (2e-10 dx), and that
    round-off grows through the flow (30-100x per 64 steps here, see
    test_rest_density_only_scales_pressure), so after 50 steps they agree to 1e-6 dx. The f32
    world far away agrees with the f64 one to 1e-3 dx: f32 round-off (6e-8 of coordinates up
    to 24, ~3e-6 dx) grown alike; a world that lost its precision there would be off by
    dx / 16 (half of f32's 0.0625 resolution at 1e6) from the first step."""
    steps = 50
    ref = _dam_at(0.0, "f64")
    ref.step(steps)
    far64, far32 = _dam_at(1e6, "f64"), _dam_at(1e6, "f32")
    far64.step(steps)
    far32.step(steps)
    np.testing.assert_allclose(far64.positions - 1e6, ref.positions, rtol=0, atol=1e-6 * DX)
    np.testing.assert_allclose(far32.positions - 1e6, ref.positions, rtol=0, atol=1e-3 * DX)


# --------------------------------------------------------------------------- 4. long run

TANK = (6.0, 6.0, 3.0)  # width, height, depth: 48 fluid particles in 2 wall layers


def _rest_in_tank(w: sloshy.SphWorld, steps: int, depth: float) -> np.ndarray:
    """Steps a resting tank in chunks of 1000, checking after each: no particle lost or
    non-finite, all inside the walls, none within half a spacing of a wall particle (inside the
    wall). Returns the per-particle kinetic energy / (m g H) after each chunk."""
    n = w.n_fluid
    scale = energy_scale(w, depth)
    ke = []
    for _ in range(steps // 1000):
        w.step(1000)
        x = w.positions
        assert w.n_fluid == n and x.shape == (n, 2) and np.isfinite(x).all(), w.steps
        assert inside_walls(w, scenes.default_wall_layers(w)), w.steps
        assert min_wall_distance(w) > 0.5 * DX, w.steps
        ke.append(w.kinetic_energy() / scale)
    return np.array(ke)


def _assert_settled(w: sloshy.SphWorld, ke: np.ndarray, depth: float) -> None:
    """After 20k steps (10 s: 10 ramp times, thousands of acoustic crossings H / c0 = 3 ms)
    the tank is at rest: kinetic energy per particle below 1e-3 m g H, i.e. rms speeds under
    0.045 sqrt(g H), a few percent of a real sloshing mode's speed; and no growth since
    (an instability grows exponentially: the least-squares trend of log KE over the last 80
    chunks may not double it, whereas noise at rest has no trend). The free surface is where
    the fluid was put:
    the top row (depth - dx / 2 above the floor) moves up by less than half a spacing
    (a 1 % density change would move it by 3 cm)."""
    assert (ke[19:] < 1e-3).all(), ke
    chunks = np.arange(len(ke))[19:]
    trend = np.polyfit(chunks, np.log(ke[19:]), 1)[0] * (chunks[-1] - chunks[0])
    assert trend < np.log(2), (trend, ke)
    top = scenes.default_wall_layers(w) * DX + depth - DX / 2
    assert w.positions[:, 1].max() < top + DX / 2


RESTING = [
    pytest.param("wcsph", "f64", {}, 100_000, id="wcsph-f64-100k"),
    pytest.param("wcsph", "f32", {}, 100_000, id="wcsph-f32-100k"),
    pytest.param(
        "delta_sph",
        "f64",
        {"dt": 2.5e-4},
        100_000,
        id="delta_sph-100k",
    ),
    # DFSPH's walls extrapolate the fluid's stiffness (src/solver/dfsph.rs): with each
    # particle's own mirrored it kept ~5e-3 m g H per particle circulating for good
    pytest.param("dfsph", "f64", {}, 100_000, id="dfsph-100k"),
    # more neighbours: with unrelaxed Jacobi iterations (src/solver/dfsph.rs) these diverged
    # within 0.8 s (h = 1.3 dx, 36 particles) and 1.1 s (Wendland C2, h = 1.5 dx)
    pytest.param("dfsph", "f64", {"h": 1.3 * DX, "spacing": DX}, 100_000, id="dfsph-h1.3dx-100k"),
    pytest.param(
        "dfsph",
        "f64",
        {"kernel": "wendland_c2", "h": 1.5 * DX, "spacing": DX},
        100_000,
        id="dfsph-wendland-h1.5dx-100k",
    ),
    # Adami walls: their extrapolated pressure is not the gradient of an energy, and without
    # the acoustic contact pressure (particles.rs, WallImpedance) this tank gained energy at
    # h = dx from 1.5e-5 to 7e-2 m g H per particle in 10 s, no-slip or free-slip, and at
    # h = 1.3 dx diverged at 22 s with free-slip walls; the issue asks for both slips at both
    # smoothing lengths, with the scene's default wall layers (2, then 3)
    *(
        pytest.param(
            "wcsph",
            "f64",
            {"wall_model": "adami", "wall_slip": slip, "h": h, "spacing": DX},
            100_000,
            id=f"adami-{slip}-h{h / DX:g}dx-100k",
        )
        for h in (DX, 1.3 * DX)
        for slip in ("no-slip", "free-slip")
    ),
    pytest.param(
        "delta_sph",
        "f64",
        {"wall_model": "adami", "wall_slip": "free-slip"},
        100_000,
        id="delta_sph-adami-free-slip-100k",
    ),
]


@pytest.mark.parametrize(("solver", "precision", "extra", "steps"), RESTING)
def test_resting_tank_stays_at_rest(solver, precision, extra, steps):
    """A 6 x 6 tank filled 3 deep, from the lattice with gravity ramped in over 1 s, for
    100,000 steps (50 s; ~1.5 s of wall time here): stability, not accuracy (the tank scene
    refuses dfsph, and wcsph except with Adami walls and the quintic spline, for their
    pressures, scenes.TANK_REFUSALS; preflight is off for them here)."""
    width, height, depth = TANK
    extra = {"wall_model": "summation", **extra}
    w = scenes.hydrostatic_tank(
        width,
        height,
        depth,
        ramp_time=1.0,
        solver=solver,
        precision=precision,
        preflight="warn" if solver == "delta_sph" and extra["wall_model"] != "summation" else "off",
        **extra,
    )
    ke = _rest_in_tank(w, steps, depth)
    _assert_settled(w, ke, depth)


def test_dfsph_relieves_an_over_pressure():
    """DFSPH's density solve only adds compression-correcting stiffness within a step (kappa
    >= 0); what relieves a pressure above what the fluid needs is the warm start, which
    carries half of the last step's into the next. A settled tank (the 48-particle tank, 20 s)
    given ten times its stiffness: the pressure must fall back to the settled field (RMS
    within 1 % of its largest value after 1,000 steps, 0.5 s) without stirring the fluid
    (kinetic energy below 1e-4 m g H per particle throughout, the tank-at-rest criterion): a
    solve that kept an over-push (the full warm start) would hold it for good."""
    width, height, depth = TANK
    w = scenes.hydrostatic_tank(
        width, height, depth, ramp_time=1.0, solver="dfsph", wall_model="summation",
        preflight="off",
    )  # fmt: skip
    w.step(40_000)
    settled = w.pressures
    stiffness = 10.0 * np.asarray(w.solver_state()["stiffness"])
    w.set_solver_state({"stiffness": stiffness})
    np.testing.assert_array_equal(w.solver_state()["stiffness"], stiffness)
    scale = energy_scale(w, depth)
    ke0 = w.kinetic_energy() / scale
    w.step(1)
    # the kick was felt: the first step's pressure is above the settled field
    assert w.pressures.max() > 2.0 * settled.max()
    assert w.kinetic_energy() / scale > ke0
    for _ in range(100):
        w.step(10)
        assert w.kinetic_energy() / scale < 1e-4, w.steps
    rms = np.sqrt(np.mean((w.pressures - settled) ** 2))
    assert rms < 0.01 * settled.max(), rms / settled.max()


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_builtin_hydrostatic_tank_rests_for_100k_steps(precision):
    """The built-in "hydrostatic" scene (24 x 16, filled 8 deep, 768 particles) for 100,000
    steps, with the checks of test_resting_tank_stays_at_rest."""
    w = scenes.hydrostatic_tank(
        24.0, 16.0, 8.0, ramp_time=1.0, precision=precision, solver="wcsph",
        wall_model="summation", preflight="off",
    )  # fmt: skip
    ke = _rest_in_tank(w, 100_000, 8.0)
    _assert_settled(w, ke, 8.0)


# --------------------------------------------------------------------------- 5. pre-flight


def test_close_and_coincident_particles_are_found():
    lattice = sloshy.sample_lattice((1.0, 1.0), (3.0, 3.0), DX)
    w = sloshy.SphWorld(preflight="off")
    w.add_fluid(lattice)
    assert w.check() == []
    # a pair just inside half a spacing is close, one just outside is not
    w.add_fluid([[6.0, 6.0], [6.0 + 0.49 * DX, 6.0], [8.0, 8.0], [8.0 + 0.51 * DX, 8.0]])
    found = w.check()
    assert [c for c, _ in found] == ["close_particles"], found
    n = len(lattice)
    assert "1 pair(s)" in found[0][1] and f"{n} and {n + 1}" in found[0][1]
    w.add_fluid([lattice[4]])  # coincident with particle 4: the closest pair is then that one
    found = w.check()
    assert [c for c, _ in found] == ["coincident_particles"], found
    assert "2 pair(s)" in found[0][1] and f"4 and {n + 4}" in found[0][1]


def test_fluid_inside_a_wall_is_found():
    w = small_dam()
    assert w.check() == []
    wall = w.boundary_positions
    k = int(np.argmin(np.hypot(wall[:, 0] - 0.25, wall[:, 1] - 8.25)))
    w.add_fluid([wall[k] + [0.1, 0.0]])
    found = w.check()
    assert [c for c, _ in found] == ["fluid_in_wall"], found
    assert f"fluid {w.n_fluid - 1}" in found[0][1] and f"wall particle {k}" in found[0][1]


def _safe_dt(finding: str) -> float:
    m = re.search(r"the largest safe dt is about ([0-9.]+e-?[0-9]+)", finding)
    assert m, finding
    return float(m.group(1))


def _one_row(**params) -> sloshy.SphWorld:
    # a single row of fluid on a floor: no height to fall from, so no flow speed; DFSPH (no
    # sound speed either) is then bound by gravity's force condition
    return scenes.hydrostatic_tank(8.0, 6.0, DX, preflight="off", **params)


DT_CASES = [
    # (scene, solver, extra params, binding condition, its stability bound in the docs'
    # published forms: Courant number 1, nu dt / h^2 = 1/4, a dt^2 / 2 = h / 2)
    pytest.param(small_dam, "wcsph", {}, "cfl", H / (C0 + U_FALL), id="wcsph-cfl"),
    pytest.param(small_dam, "dfsph", {}, "cfl", H / U_FALL, id="dfsph-cfl"),
    pytest.param(
        small_dam, "wcsph", {"viscosity": 375.0}, "viscous", 0.25 * H * H / 375.0, id="viscous"
    ),
    pytest.param(_one_row, "dfsph", {}, "force", math.sqrt(H / G), id="dfsph-force"),
    pytest.param(
        small_dam,
        "delta_sph",
        {},
        "cfl",
        H / (C0 + U_FALL),
        id="delta_sph-cfl",
    ),
]


@pytest.mark.parametrize(("scene", "solver", "extra", "condition", "bound"), DT_CASES)
def test_dt_above_the_limit_names_the_condition_and_a_safe_dt(
    scene, solver, extra, condition, bound
):
    """A fixed dt far above every limit (dt = 1e-2, 1 for DFSPH) is reported with the binding
    condition and a largest safe dt, which must lie between the recommended limit (0.4, 1/8,
    1/4 of the formulas) and the stability bound; stepping the scene at it to 3 s (the surge
    crosses the tank and back) is then stable."""
    w = scene(solver=solver, dt=1.0 if solver == "dfsph" else 1e-2, **extra)
    found = dict(w.check())
    assert list(found) == ["dt_above_limit"]
    msg = found["dt_above_limit"]
    assert f"the {condition} stability limit of solver {solver}" in msg, msg
    safe = _safe_dt(msg)
    recommended = {"cfl": 0.4, "viscous": 0.5, "force": 0.25}[condition] * bound
    # the message rounds down to 4 digits; its free-fall speed uses the extent of the particle
    # centres (7.5 of the column's 8), sqrt(8 / 7.5) = 1.033 slower than U
    assert recommended * 0.999 <= safe <= bound * 1.04, (safe, recommended, bound)
    w.dt = safe
    o = run_fixed(w, 3.0, safe)
    assert o.stable, o


def test_the_suggested_safe_dt_passes_the_check():
    w = small_dam(dt=1e-2)  # WCSPH: the limit is 0.5 / (980 + sqrt(2 g 7.5)) = 5.0397e-4
    w.dt = _safe_dt(dict(w.check())["dt_above_limit"])
    assert w.check() == []


def test_preflight_error_raises_and_steps_nothing():
    w = small_dam(preflight="error", dt=1e-2)
    before = snapshot(w)
    with pytest.raises(sloshy.PreflightError) as info:
        w.step()
    e = info.value
    assert isinstance(e, ValueError) and "nothing was stepped" in str(e)
    assert [c for c, _ in e.findings] == ["dt_above_limit"]
    assert all(isinstance(m, str) and m for _, m in e.findings)
    assert w.steps == 0
    assert_same_state(before, snapshot(w))
    # still armed: the next attempt, by step_until too, raises again
    with pytest.raises(sloshy.PreflightError):
        w.step_until(1.0)
    assert_same_state(before, snapshot(w))
    recommended = re.search(r"the recommended one ([0-9.]+e-?[0-9]+)", e.findings[0][1])
    assert recommended, e.findings
    w.dt = float(recommended.group(1))
    w.step(3)
    assert w.steps == 3


def test_preflight_warns_once_per_change():
    w = small_dam(preflight="warn", dt=1e-3)
    with pytest.warns(sloshy.PreflightWarning, match="^dt_above_limit") as rec:
        w.step()
    assert len(rec) == 1
    w.step()  # checked: no warning (warnings are errors in this suite)
    w.step_until(w.time + 0.01)
    # adding particles re-arms the check: the dt is still too large
    w.add_fluid([[20.0, 12.0]])
    with pytest.warns(sloshy.PreflightWarning, match="^dt_above_limit"):
        w.step()
    w.step()
    # so does changing dt: a safe one gives no warning, and a wall particle next to the
    # loose fluid particle gives a fluid_in_wall one
    w.dt = 2e-4
    w.step()
    w.add_boundary([[20.0, 12.1]])
    with pytest.warns(sloshy.PreflightWarning, match="^fluid_in_wall") as rec:
        w.step()
    assert len(rec) == 1
    w.step()


def test_preflight_warning_points_at_the_step_call():
    w = small_dam(preflight="warn", dt=1e-3)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        line = _line_of_next_statement()
        w.step()
    assert rec and rec[0].filename == __file__ and rec[0].lineno == line


def _line_of_next_statement() -> int:
    import inspect

    frame = inspect.currentframe()
    assert frame is not None and frame.f_back is not None
    return frame.f_back.f_lineno + 1


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph", "dfsph"])
def test_default_scenes_have_no_findings(solver):
    for w in (
        scenes.dam_break(solver=solver),
        small_dam(solver=solver, preflight="warn"),
    ):
        assert w.check() == []
        w.step()  # with the default preflight="warn": a warning would be an error here


def test_the_tank_at_its_defaults_has_no_findings():
    for w in (
        scenes.hydrostatic_tank(24.0, 16.0, 8.0),
        scenes.hydrostatic_tank(24.0, 16.0, 8.0, ramp_time=1.0),
        scenes.BUILTIN["hydrostatic"][0](),
    ):
        assert (w.solver, w.wall_model) == ("delta_sph", "adami")
        assert w.check() == []
        w.step()


# --------------------------------------------------------------------------- 6. describe


@pytest.mark.parametrize(
    ("solver", "kernel", "precision"),
    [
        ("wcsph", "cubic_spline", "f64"),
        ("delta_sph", "wendland_c2", "f32"),
        ("dfsph", "quintic_spline", "f64"),
        ("dfsph", "cubic_spline", "f32"),
    ],
)
def test_describe_names_solver_kernel_and_precision(solver, kernel, precision):
    w = small_dam(solver=solver, kernel=kernel, precision=precision, wall_layers=3)
    lines = w.describe().splitlines()
    prefixes = ["SphWorld:", "solver:", "kernel:", "phases:", "walls:", "domain:", "time step:"]
    for p in prefixes:
        assert sum(ln.startswith(p) for ln in lines) == 1, (p, lines)
    line = {p: next(ln for ln in lines if ln.startswith(p)) for p in prefixes}
    assert f"precision {precision}" in line["SphWorld:"]
    assert f"{w.n_fluid} fluid" in line["SphWorld:"]
    assert line["solver:"].startswith(f"solver: {solver} (")
    assert line["kernel:"].startswith(f"kernel: {kernel},")
    assert "viscosity nu = 0.08" in line["phases:"]
    assert any(ln.startswith("time-step limits now") for ln in lines)


def test_describe_says_viscosity_off():
    w = small_dam(viscosity=0.0)
    phases = next(ln for ln in w.describe().splitlines() if ln.startswith("phases:"))
    assert "viscosity off" in phases


def _binding(w: sloshy.SphWorld) -> str:
    line = next(ln for ln in w.describe().splitlines() if ln.startswith("binding:"))
    return line.split()[1]


def test_describe_names_the_binding_condition():
    # At rest the CFL step is 0.4 h / (c0 + U) (the free-fall speed U counts as the flow to
    # come) and the viscous one 0.125 h^2 / nu: viscosity binds above nu* = 0.3125 h (c0 + U)
    # (155 at the seed's c0).
    nu_star = 0.125 * H * H / (0.4 * H / (C0 + U_FALL))
    seed = scenes.dam_break()
    assert _binding(seed) == "cfl" == seed.step_limits()["binding"]
    assert _binding(small_dam(viscosity=nu_star / 4)) == "cfl"
    viscous = small_dam(viscosity=4 * nu_star)
    assert _binding(viscous) == "viscous" == viscous.step_limits()["binding"]
    # DFSPH has no sound speed: at rest its CFL step is 0.4 h / U with the free-fall speed of
    # the seed's column (particle centres 15.5 m apart), U = sqrt(2 g 15.5) = 17.4, 0.0115,
    # below gravity's force condition 0.25 sqrt(h / g) = 0.056 and the viscous 0.39
    dfsph = scenes.dam_break(solver="dfsph")
    assert _binding(dfsph) == "cfl"
    fall = 0.4 * H / math.sqrt(2 * G * 15.5)
    assert dfsph.step_limits()["recommended_dt"] == pytest.approx(fall, rel=1e-9)


def test_a_kernel_too_narrow_for_its_spacing_is_reported():
    """Wendland C2 at h = dx sums a full lattice to +3.8 % of rho0 (the kernel tests): the fluid
    starts far from rest, so the check says so; at h = 1.5 dx (+0.5 %) it is quiet, and the
    cubic spline at h = dx (+0.09 %) too."""
    found = dict(small_dam(kernel="wendland_c2").check())
    assert "kernel_resolution" in found and "+3.76 %" in found["kernel_resolution"]
    assert small_dam(kernel="wendland_c2", h=0.75, spacing=0.5).check() == []
    assert small_dam().check() == []


def test_fluid_between_wall_particles_is_inside_the_wall():
    """A fluid particle at the centre of a cell of a filled wall is 0.71 dx from its four
    nearest wall particles, beyond the 0.5 dx distance check, but nearly all of its density
    comes from walls: it is inside."""
    w = sloshy.SphWorld(domain=(0.0, 0.0, 20.0, 20.0), preflight="off")
    block = sloshy.sample_lattice((5.0, 5.0), (6.0, 6.0), DX)
    w.add_boundary(block)
    w.add_fluid(block[:10] + [0.25, 0.25])  # cell centres among the wall particles
    codes = dict(w.check())
    assert "fluid_in_wall" in codes and codes["fluid_in_wall"].startswith("10 fluid particle")
    # fluid a spacing away from a wall's face is not inside
    v = sloshy.SphWorld(domain=(0.0, 0.0, 20.0, 20.0), preflight="off")
    v.add_boundary(block)
    v.add_fluid(sloshy.sample_lattice((11.0, 5.0), (3.0, 6.0), DX))
    assert "fluid_in_wall" not in dict(v.check())


def test_fluid_in_a_corner_is_not_inside_the_wall_with_a_wide_kernel():
    """The Wendland C2 kernel at h = 2 dx (the impact case's, validation.cases): the tank's
    corner particle, dx / 2 from both walls, gets 53 % of a full lattice's density from the
    walls (a lattice sum over the corner's three quadrants), over the half that used to
    count as inside; the limit for this kernel is 61 %. One in the first wall row, between
    two of its particles (just over half a spacing from both), is still found."""
    dx = 0.05
    kw = dict(kernel="wendland_c2", h=2 * dx, spacing=dx, domain=(-0.2, -0.2, 2.2, 2.2))
    w = sloshy.SphWorld(preflight="off", **kw)
    w.add_boundary(sloshy.sample_box_walls((-0.2, -0.2), (2.4, 2.4), dx, 4))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.0), (1.0, 0.5), dx))
    assert w.check() == []
    w.add_fluid([[-0.6 * dx, 0.75]])  # in the first wall row, between two of its particles
    codes = dict(w.check())
    assert "fluid_in_wall" in codes and codes["fluid_in_wall"].startswith("1 fluid particle")
    assert "more than 61 %" in codes["fluid_in_wall"], codes


def test_an_adaptive_step_above_the_stability_limit_is_reported():
    """dt_safety multiplies the recommended limits (0.4, 0.125, 0.25) against the stability
    ones (1, 0.25, 1 for WCSPH): above 2 the viscous step passes the diffusion bound, above
    2.5 the acoustic one Courant number 1; the check names them and the largest safe factor,
    2; 1 is quiet."""
    found = dict(small_dam(time_step="adaptive", dt_safety=10.0).check())
    assert "dt_above_limit" in found and "dt_safety <= 2.000" in found["dt_above_limit"]
    assert "the cfl and viscous and force stability limit" in found["dt_above_limit"]
    assert small_dam(time_step="adaptive").check() == []


def test_dt_is_the_cap_and_last_dt_the_step_taken():
    """With an adaptive step, dt is the largest allowed and last_dt the step taken, so reading
    dt and writing it back changes nothing."""
    w = small_dam(time_step="adaptive", dt=5e-4)
    w.step_until(0.0011)
    assert w.dt == 5e-4 and w.last_dt < 5e-4
    w.dt = w.dt
    assert w.dt == 5e-4 and "at most 5e-4" in w.describe()


def test_dfsph_reports_the_mean_compression_it_leaves():
    """solver_stats()["density_error"] is the mean compression max(rho - rho_lattice, 0) /
    rho0 the step predicts, and "converged" means it is within density_tolerance: measured
    independently from the densities the world then has (the prediction is linear in dt, so
    the two agree to about 1 %)."""
    w = scenes.dam_break(solver="dfsph", time_step="adaptive", dt=0.01)
    tol = w.parameters()["density_tolerance"]
    errors = []
    for _ in range(40):
        w.step()
        s = w.solver_stats()
        measured = np.mean(np.maximum(w.densities - w.rest_density, 0.0)) / w.rest_density
        assert s["density_error"] == pytest.approx(measured, rel=0.02, abs=1e-6)
        assert s["converged"] == (s["density_error"] <= tol and s["density_iterations"] < 100)
        errors.append(s["density_error"])
    assert max(errors) > 10 * 1e-6  # the comparison is not between zeros
