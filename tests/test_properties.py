"""Property tests on generated particle sets: the symmetries and conservation laws that the
discretisation guarantees (DESIGN.md section 1), and the determinism contract."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sloshy
from conftest import CI_MAX_EXAMPLES, examples, jittered_block, steps_until_split

seeds = st.integers(0, 2**32 - 1)
sizes = st.integers(2, 9)
jitters = st.floats(0.0, 0.45)
precisions = st.sampled_from(["f64", "f32"])
DX = 0.5
#: Every solver x wall model: the properties below hold for each (DESIGN.md section 5).
METHODS = [
    {"solver": solver, "wall_model": wall}
    for solver in ("wcsph", "delta_sph", "dfsph")
    for wall in ("summation", "adami")
]
methods = st.sampled_from(METHODS)
#: Monaghan's artificial viscosity in place of the laminar term (WCSPH and delta-SPH only).
ARTIFICIAL = [
    {"solver": "wcsph", "wall_model": "adami", "viscosity_model": "artificial"},
    {"solver": "delta_sph", "wall_model": "summation", "viscosity_model": "artificial"},
]
EPS = {"f64": float(np.finfo(np.float64).eps), "f32": float(np.finfo(np.float32).eps)}


@st.composite
def particle_sets(draw, max_side: int = 8, jitter: float = 0.3) -> np.ndarray:
    """An nx x ny lattice of spacing DX, each particle moved by up to jitter * DX: the sizes and
    every offset drawn by hypothesis, so that a failure shrinks towards a small, plain lattice."""
    nx, ny = draw(st.integers(2, max_side)), draw(st.integers(2, max_side))
    offsets = draw(hnp.arrays(np.float64, (nx * ny, 2), elements=st.floats(-jitter, jitter)))
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    return (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5 + offsets) * DX


def velocity_sets(n: int, speed: float = 2.0):
    return hnp.arrays(np.float64, (n, 2), elements=st.floats(-speed, speed))


def brute_force_pairs(x: np.ndarray, radius) -> set[tuple[int, int]]:
    d = x[:, None, :] - x[None, :, :]
    d2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]  # the order of the Rust sum
    i, j = np.nonzero((d2 < radius * radius) & ~np.eye(len(x), dtype=bool))
    return set(zip(i.tolist(), j.tolist(), strict=True))


@settings(max_examples=examples(60))
@given(
    seed=seeds,
    nx=sizes,
    ny=sizes,
    jitter=jitters,
    h=st.sampled_from([0.3, 0.5, 0.8]),
    precision=precisions,
    offset=st.sampled_from([0.0, 1234.5]),
)
def test_neighbour_relation_is_symmetric_and_exact(seed, nx, ny, jitter, h, precision, offset):
    rng = np.random.default_rng(seed)
    x = jittered_block(rng, nx, ny, 0.5, jitter) + offset
    w = sloshy.SphWorld(preflight="off", h=h, spacing=0.5, precision=precision)
    w.add_fluid(x)
    pairs = {tuple(p) for p in w.neighbor_pairs().tolist()}
    assert pairs == {(j, i) for i, j in pairs}
    # numpy in the world's precision computes the same distances, so the sets must be equal
    dtype = np.float64 if precision == "f64" else np.float32
    assert pairs == brute_force_pairs(x.astype(dtype), dtype(2 * h))


def _free_blob(seed: int, nx: int, ny: int, jitter: float, **kw) -> sloshy.SphWorld:
    rng = np.random.default_rng(seed)
    w = sloshy.SphWorld(preflight="off", gravity=(0.0, 0.0), sound_speed=40.0, **kw)
    x = jittered_block(rng, nx, ny, 0.5, jitter)
    w.add_fluid(x, rng.uniform(-1.0, 1.0, size=x.shape))
    return w


def _momentum_drift(w: sloshy.SphWorld, steps: int) -> tuple[float, float]:
    """|P_end - P_start| and its round-off scale: the total impulse, sum over steps of
    m |dv|, plus m sum |v| (the momentum sum itself rounds at that scale)."""
    p0, scale = w.linear_momentum(), 0.0
    for _ in range(steps):
        v0 = w.velocities
        w.step()
        scale += w.mass * np.linalg.norm(w.velocities - v0, axis=1).sum()
    scale += w.mass * np.linalg.norm(w.velocities, axis=1).sum()
    return float(np.linalg.norm(w.linear_momentum() - p0)), scale


@settings(max_examples=examples(30))
@given(
    seed=seeds,
    nx=sizes,
    ny=sizes,
    jitter=st.floats(0.05, 0.45),
    nu=st.sampled_from([0.0, 0.08, 1.0]),
    solver=st.sampled_from(["wcsph", "delta_sph", "dfsph"]),
)
def test_momentum_is_conserved_to_round_off(seed, nx, ny, jitter, nu, solver):
    # No gravity, no walls: pressure and (symmetric) viscous forces are pairwise
    # antisymmetric, so the total momentum changes only by summation round-off; for every
    # solver (delta-SPH's diffusion changes densities only, DFSPH's pressure acceleration
    # -m0 (k_i + k_j) grad W_ij is antisymmetric too). Unclamped pressure, so that
    # free-surface tension acts too. (With walls no solver conserves momentum: walls push.)
    w = _free_blob(seed, nx, ny, jitter, viscosity=nu, clamp_pressure=False, solver=solver)
    drift, scale = _momentum_drift(w, 20)
    assert drift <= 1e-13 * scale


def test_seed_viscosity_form_is_not_antisymmetric():
    # The seed's rho_ij = rho_j breaks pairwise symmetry where densities differ: the same test
    # then fails by many orders of magnitude, which shows the test above can fail.
    w = _free_blob(1, 6, 6, 0.4, viscosity=1.0, viscosity_form="seed", clamp_pressure=False)
    drift, scale = _momentum_drift(w, 20)
    assert drift > 1e-6 * scale


@settings(max_examples=examples(25))
@given(data=st.data(), walls=st.booleans(), precision=precisions)
def test_no_particle_is_created_lost_or_reordered(data, walls, precision):
    """Row k is particle k, every step: the count stays, and each row moves exactly as
    symplectic Euler moves it, x' = x + dt v' with its own new velocity v', up to the round-off
    of that update (a relative eps on dt v' and half an ulp of x on each side). A particle
    created, lost or put in another row breaks this by a fraction of a spacing, 100 times more
    than dt |v'| here."""
    x = data.draw(particle_sets())
    v = data.draw(velocity_sets(len(x)))
    # c0 = 40 (Mach ~ 0.05): jittered starts relax without blowing up
    w = sloshy.SphWorld(preflight="off", precision=precision, sound_speed=40.0)
    if walls:
        width = DX * math.ceil((x[:, 0].max() + 2.5) / DX)  # the inner face dx past the fluid
        w.add_boundary(sloshy.sample_box_walls((-1.0, -1.0), (width, 12.0), DX, 2))
    w.add_fluid(x, v)
    n, eps = len(x), EPS[precision]
    for _ in range(20):
        x0 = w.positions
        w.step()
        x1, v1 = w.positions, w.velocities
        assert w.n_fluid == n and x1.shape == v1.shape == (n, 2)
        assert np.isfinite(x1).all()
        bound = w.dt * np.abs(v1) * (1 + 4 * eps) + 2 * eps * (np.abs(x0) + np.abs(x1)) + 1e-300
        assert (np.abs(x1 - x0) <= bound).all(), np.abs(x1 - x0) / bound


@settings(max_examples=examples(25))
@given(
    data=st.data(),
    kernel=st.sampled_from(["cubic_spline", "wendland_c2", "quintic_spline"]),
    delta=st.sampled_from([0.1, 0.2, 1.0]),
)
def test_density_diffusion_is_conservative(data, kernel, delta):
    """delta-SPH's density diffusion D_i = c sum_j psi_ij F_ij V_j, with psi_ij antisymmetric
    and F_ij symmetric, only moves density between particles: sum_i V_i D_i = 0 (V_i = m /
    rho_i). At rest, without gravity and below the rest density (the clamped pressure is zero,
    so no force acts and the new velocities, which the symplectic density update sums, are zero
    too) the continuity term m sum_j v'_ij . grad W_ij is exactly zero, so one step changes each
    density by dt D_i alone, and sum_i V_i (rho_i' - rho_i)
    vanishes up to round-off. Its bound: rho_i' = rho_i + dt D_i is rounded once (eps / 2
    |rho_i'|), and the rounding of D_i's own sum is a few eps |dt D_i|, smaller since
    |dt D_i| < rho_i; 8 eps sum_i V_i rho_i' (8 eps times the fluid's mass) covers both with
    room. A non-conservative term (V_i for V_j, a psi that is not antisymmetric) leaves a
    fraction of sum_i V_i |rho_i' - rho_i| itself, which the last line requires to be far above
    the bound."""
    x = data.draw(particle_sets())
    # densities alternating by +-40 along the rows, plus up to 10 drawn, all at most rho0:
    # neighbours always differ, so there is density to diffuse
    jitter = data.draw(hnp.arrays(np.float64, len(x), elements=st.floats(-10.0, 10.0)))
    rho = 950.0 + 40.0 * (-1.0) ** np.arange(len(x)) + jitter
    w = sloshy.SphWorld(preflight="off", solver="delta_sph", kernel=kernel, gravity=(0.0, 0.0),
                        sound_speed=40.0, density_diffusion=delta, spacing=DX)  # fmt: skip
    w.add_fluid(x)
    w.set_solver_state({"densities": rho})
    r0 = w.densities
    np.testing.assert_array_equal(r0, rho)
    w.step()
    r1 = w.densities
    volume = w.mass / r0
    moved = volume * (r1 - r0)  # dt V_i D_i
    scale = float((volume * r1).sum())
    assert abs(moved.sum()) <= 8 * EPS["f64"] * scale
    assert np.abs(moved).sum() > 1e-7 * scale  # the diffusion did act


def _cubic_spline(r: np.ndarray, h: float) -> np.ndarray:
    """W(r) of the 2D cubic spline (DESIGN.md section 1), written out independently."""
    q = r / h
    sigma = 10.0 / (7.0 * math.pi * h * h)
    inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
    outer = 0.25 * np.clip(2.0 - q, 0.0, None) ** 3
    return sigma * np.where(q < 1.0, inner, outer)


def _grid_sum_error(h: float, s: float) -> float:
    """The largest relative error of the rectangle rule s^2 sum_k W(x_k - x_j) on a grid of
    spacing s, over 8 x 8 offsets of the particle x_j within a grid cell: how far a probe-grid
    integral of one particle's kernel can be from 1 (its exact integral)."""
    k = np.arange(-math.ceil(2 * h / s) - 1, math.ceil(2 * h / s) + 2) * s
    worst = 0.0
    for a in np.arange(8) / 8 * s:
        for b in np.arange(8) / 8 * s:
            gx, gy = np.meshgrid(k + a, k + b)
            worst = max(worst, abs(s * s * _cubic_spline(np.hypot(gx, gy), h).sum() - 1.0))
    return worst


@settings(max_examples=examples(8))
@given(x=particle_sets(max_side=6, jitter=0.45))
def test_summation_density_integrates_to_the_fluid_mass(x):
    """The summation density is a field, rho(p) = sum_j m W(p - x_j), whose integral is
    sum_j m (each kernel integrates to 1): the fluid's mass. It is read at the points p of a
    probe grid of spacing s = h / 4 by placing a probe particle there (its own density is
    m W(0) + rho(p)), the probes of one world more than a support radius apart so that they do
    not see one another. The rectangle rule s^2 sum_p rho(p) then equals the mass up to the
    grid's quadrature error of one kernel (computed from the kernel's formula alone, 1.4e-5
    here); a missed neighbour, a wrong normalisation or a wrong mass is off by far more."""
    h = DX
    s, support = h / 4, 2 * h
    stride = math.floor(support / s) + 1  # probes of one world stride * s > support apart
    lo, hi = x.min(axis=0) - support - s, x.max(axis=0) + support + s
    gx, gy = np.arange(lo[0], hi[0], s), np.arange(lo[1], hi[1], s)
    w0 = 10.0 / (7.0 * math.pi * h * h)  # W(0) of the cubic spline
    total, mass = 0.0, None
    for a in range(stride):
        for b in range(stride):
            px, py = np.meshgrid(gx[a::stride], gy[b::stride])
            probes = np.stack([px.ravel(), py.ravel()], axis=1)
            w = sloshy.SphWorld(preflight="off", h=h, spacing=DX)
            w.add_fluid(x)
            rows = w.add_fluid(probes)
            mass = w.mass
            total += float((w.densities[rows] - mass * w0).sum())
    fluid_mass = mass * len(x)
    tol = 2 * _grid_sum_error(h, s) + 1e-12
    assert abs(s * s * total - fluid_mass) <= tol * fluid_mass


@settings(max_examples=examples(15))
@given(seed=seeds, nx=sizes, ny=sizes, precision=precisions)
def test_boundary_particles_never_move(seed, nx, ny, precision):
    rng = np.random.default_rng(seed)
    w = sloshy.SphWorld(preflight="off", precision=precision)
    walls = sloshy.sample_box_walls((-1.0, -1.0), (nx * 0.5 + 2, 10.0), 0.5, 2)
    walls = walls[rng.permutation(len(walls))]
    w.add_boundary(walls)
    w.add_fluid(jittered_block(rng, nx, ny, 0.5, 0.2), rng.uniform(-2, 2, size=(nx * ny, 2)))
    expected = walls.astype(np.float32).astype(np.float64) if precision == "f32" else walls
    np.testing.assert_array_equal(w.boundary_positions, expected)
    w.step(100)
    np.testing.assert_array_equal(w.boundary_positions, expected)  # bitwise


def _scene(rng, nx, ny, jitter):
    fluid = jittered_block(rng, nx, ny, 0.5, jitter, origin=(0.0, 0.0))
    vel = rng.uniform(-1.0, 1.0, size=fluid.shape)
    walls = sloshy.sample_box_walls((-1.0, -1.0), (nx * 0.5 + 2.0, ny * 0.5 + 4.0), 0.5, 2)
    return fluid, vel, walls


def _run(fluid, vel, walls, steps=15, **kw):
    # c0 = 40 (Mach ~ 0.05 for these velocities) instead of the seed's 980, so that jittered
    # starts relax gently instead of exploding, which would amplify round-off.
    kw.setdefault("sound_speed", 40.0)
    w = sloshy.SphWorld(preflight="off", **kw)
    w.add_boundary(walls)
    w.add_fluid(fluid, vel)
    w.step(steps)
    return w


@settings(max_examples=examples(20))
@given(
    seed=seeds,
    nx=sizes,
    ny=sizes,
    jitter=st.floats(0.01, 0.45),
    precision=precisions,
    method=methods,
)
def test_permutation_invariance_row_for_row(seed, nx, ny, jitter, precision, method):
    # Within a grid cell particles are ordered by position, so the sums, and hence the results,
    # do not depend on the order particles were added in: bitwise, row for row.
    rng = np.random.default_rng(seed)
    fluid, vel, walls = _scene(rng, nx, ny, jitter)
    a = _run(fluid, vel, walls, precision=precision, **method)
    pf, pb = rng.permutation(len(fluid)), rng.permutation(len(walls))
    b = _run(fluid[pf], vel[pf], walls[pb], precision=precision, **method)
    for name in ("positions", "velocities", "densities", "pressures"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name)[pf], err_msg=name)
    np.testing.assert_array_equal(b.boundary_densities, a.boundary_densities[pb])
    np.testing.assert_array_equal(b.boundary_pressures, a.boundary_pressures[pb])


@settings(max_examples=examples(20))
@given(
    seed=seeds,
    nx=sizes,
    ny=sizes,
    shift=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    method=methods,
)
def test_translation_invariance(seed, nx, ny, shift, method):
    rng = np.random.default_rng(seed)
    fluid, vel, walls = _scene(rng, nx, ny, 0.3)
    s = np.asarray(shift)
    a = _run(fluid, vel, walls, **method)
    b = _run(fluid + s, vel, walls + s, **method)
    # Only round-off of the shifted coordinates differs: |x| <= 60 gives ulp ~ 1e-14, amplified
    # over 15 steps by a few orders at most.
    np.testing.assert_allclose(b.positions - s, a.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.velocities, a.velocities, rtol=0, atol=1e-6)
    np.testing.assert_allclose(b.densities, a.densities, rtol=1e-9)


@settings(max_examples=examples(15))
@given(seed=seeds, half=st.integers(1, 5), ny=sizes, on_axis=st.booleans(), method=methods)
def test_mirror_symmetric_scene_stays_mirror_symmetric(seed, half, ny, on_axis, method):
    # A scene symmetric about x = 0 (fluid, velocities and walls); gravity along -y.
    rng = np.random.default_rng(seed)
    right = jittered_block(rng, half, ny, 0.5, 0.3, origin=(0.1, 0.0))
    v_right = rng.uniform(-1.0, 1.0, size=right.shape)
    mirror = np.array([-1.0, 1.0])
    fluid = np.vstack([right, right * mirror])
    vel = np.vstack([v_right, v_right * mirror])
    if on_axis:  # particles on the axis are their own mirror images
        axis = np.stack([np.zeros(ny), 0.25 + 0.5 * np.arange(ny)], axis=1)
        fluid = np.vstack([fluid, axis])
        vel = np.vstack([vel, np.stack([np.zeros(ny), rng.uniform(-1, 1, ny)], axis=1)])
    width = 2 * (half * 0.5 + 1.5)
    walls = sloshy.sample_box_walls((-width / 2, -1.0), (width, ny * 0.5 + 4.0), 0.5, 2)
    w = _run(fluid, vel, walls, steps=40, **method)
    x, v, n = w.positions, w.velocities, len(right)
    # Mirrored pairs see mirrored sums in another order: round-off (1e-16) grows over 40
    # steps (DFSPH's iterated solves amplify it most, to about 1e-9 in x); the bounds, 1e-8 in
    # x (2e-8 dx) and 1e-5 in v, are still orders below any real asymmetry, which moves a
    # particle by a share of g dt^2 = 2.5e-6 per step.
    np.testing.assert_allclose(x[n : 2 * n], x[:n] * mirror, atol=1e-8)
    np.testing.assert_allclose(v[n : 2 * n], v[:n] * mirror, atol=1e-5)
    np.testing.assert_allclose(w.densities[n : 2 * n], w.densities[:n], rtol=1e-7)
    if on_axis:
        np.testing.assert_allclose(x[2 * n :, 0], 0.0, atol=1e-8)


#: The smallest piece of a parallel pass (src/particles.rs MIN_LEN: neighbour and wall
#: passes), of the element-wise passes (equation of state, DFSPH's stiffness updates: 1024),
#: of DFSPH's error sums (4096 per chunk) and of the half-shell density and force passes
#: (src/neighbors: strips of at least STRIP_LEN = 256 points, run on one thread below
#: SERIAL_LEN = 2048). The thread test's world has more than three times the largest, so
#: that with 3 threads every kind of pass is cut into pieces that different threads run.
CHUNKS = {
    "particle passes": 256,
    "element-wise passes": 1024,
    "error sums": 4096,
    "half-shell strips": 256,
    "serial below": 2048,
}
THREAD_NX, THREAD_NY = 120, 110  # 13,200 fluid particles
STEPS = 12


@pytest.mark.parametrize("precision", ["f64", "f32"])
@pytest.mark.parametrize(
    "method", METHODS + ARTIFICIAL, ids=lambda m: "-".join(str(v) for v in m.values())
)
def test_thread_count_gives_bitwise_equal_results(method, precision):
    """1 and 3 threads give bitwise equal states, for every solver x wall model, on a world
    large enough that the passes split (checked: more than one worker computed the force
    pass)."""
    assert THREAD_NX * THREAD_NY > 3 * max(CHUNKS.values())
    rng = np.random.default_rng(7)
    fluid, vel, walls = _scene(rng, THREAD_NX, THREAD_NY, 0.3)
    # DFSPH's steps are tens of passes each (its solves' iterations): 4 of them split as much
    steps = 4 if method["solver"] == "dfsph" else STEPS
    b = _run(fluid, vel, walls, steps=0, precision=precision, threads=3, **method)
    workers = steps_until_split(b, steps, 50 * steps)
    assert max(workers) >= 2, f"the work never split across threads: {workers}"
    a = _run(fluid, vel, walls, steps=len(workers), precision=precision, threads=1, **method)
    assert a.force_pass_threads == 1
    for name in ("positions", "velocities", "densities", "pressures", "boundary_densities",
                 "boundary_pressures"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)

    assert a.kinetic_energy() == b.kinetic_energy()
    np.testing.assert_array_equal(a.linear_momentum(), b.linear_momentum())
    if method["solver"] == "dfsph":
        assert a.solver_stats() == b.solver_stats()


@settings(max_examples=examples(10))
@given(seed=seeds, far=st.sampled_from([1e3, 1e7, -1e12]), precision=precisions)
def test_a_stray_particle_far_away_changes_nothing_else(seed, far, precision):
    # It stretches the bounding box over up to 1e24 cells: the grid must stay exact (it then
    # stores only occupied cells) and the stray must not interact.
    rng = np.random.default_rng(seed)
    fluid, vel, walls = _scene(rng, 6, 6, 0.3)
    a = _run(fluid, vel, walls, precision=precision)
    b = _run(np.vstack([fluid, [[far, far]]]), np.vstack([vel, [[0.0, 0.0]]]), walls,
             precision=precision)  # fmt: skip
    tol = 1e-9 if precision == "f64" else 1e-3
    np.testing.assert_allclose(b.positions[:-1], a.positions, atol=tol)
    np.testing.assert_allclose(b.densities[:-1], a.densities, rtol=tol)
    expected_x = float(np.float32(far)) if precision == "f32" else far
    assert b.positions[-1, 0] == expected_x  # it falls straight down, far away


@settings(max_examples=examples(10))
@given(seed=seeds, nx=sizes, ny=sizes, precision=precisions)
def test_neighbour_lists_follow_the_cells(seed, nx, ny, precision):
    # the lists hold the same pairs, summed in their build's order instead of the step's
    # cells: the runs differ by round-off, within the tolerances of the far-particle test
    # above (the same kind of reordering)
    rng = np.random.default_rng(seed)
    fluid, vel, walls = _scene(rng, 2 * nx, 2 * ny, 0.3)
    a = _run(fluid, vel, walls, steps=30, precision=precision, neighbor_lists=False)
    b = _run(fluid, vel, walls, steps=30, precision=precision)
    assert b.neighbor_lists and not a.neighbor_lists
    assert a.neighbor_builds == 0 and 1 <= b.neighbor_builds <= 30
    tol = 1e-9 if precision == "f64" else 1e-3
    np.testing.assert_allclose(b.positions, a.positions, atol=tol)
    np.testing.assert_allclose(b.velocities, a.velocities, atol=tol)
    np.testing.assert_allclose(b.densities, a.densities, rtol=tol)


@pytest.mark.parametrize("env", [{"SLOSHY_HYPOTHESIS": "ci"}, {"CI": "true"}])
def test_the_ci_profile_is_loaded_explicitly(env):
    """What .ci/run sets (SLOSHY_HYPOTHESIS=ci), or CI alone as CI services set it, loads this
    suite's "ci" profile: derandomized, no deadline, bounded."""
    base = {k: v for k, v in os.environ.items() if k not in ("CI", "SLOSHY_HYPOTHESIS")}
    code = (
        "import conftest, hypothesis; s = hypothesis.settings.default; "
        "print(s.derandomize, s.deadline, s.max_examples)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parent, env=base | env,
                         capture_output=True, text=True, check=True, timeout=60)  # fmt: skip
    assert out.stdout.split() == ["True", "None", str(CI_MAX_EXAMPLES)]
