"""The Python API contract of DESIGN.md section 4: names, defaults, types and copies."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import sloshy


def test_contract_names_exist():
    assert isinstance(sloshy.__version__, str) and sloshy.__version__.count(".") == 2
    for name in [
        "add_fluid", "add_boundary", "step", "positions", "velocities", "densities",
        "pressures", "boundary_positions", "boundary_densities", "boundary_pressures",
        "n_fluid", "n_boundary", "time", "steps", "dt", "total_mass", "kinetic_energy",
        "linear_momentum",
    ]:  # fmt: skip
        assert hasattr(sloshy.SphWorld, name), name
    assert callable(sloshy.scenes.dam_break) and callable(sloshy.scenes.hydrostatic_tank)
    assert issubclass(sloshy.DivergenceError, RuntimeError)
    assert sloshy.DivergenceError.__module__ == "sloshy"
    assert sloshy.SphWorld.__module__ == "sloshy._core"


def test_sound_speed_is_derived_from_the_scene_until_the_first_step():
    """c0 = 10 max(sqrt(2 |a| H), fastest particle), H the fluid's height along the body
    acceleration a (its centres' extent plus one spacing): Mach 0.1 for the fastest free fall
    the fluid can make (DESIGN.md section 1)."""
    w = sloshy.SphWorld(body_force=(0.0, -0.2))  # a = 10 down
    w.add_fluid(sloshy.sample_lattice((1.0, 1.0), (4.0, 8.0), 0.5))  # 16 rows: H = 8
    assert w.sound_speed == pytest.approx(10 * np.sqrt(2 * 10.0 * 8.0))
    assert w.stiffness == pytest.approx(1000.0 * w.sound_speed**2 / 7.0)
    assert "derived from the scene" in w.describe()
    # a faster particle raises it: a 30 m/s jet (faster than the free fall of 17.9 m/s)
    w.add_fluid([[9.0, 1.25]], [[30.0, 0.0]])
    assert w.sound_speed == pytest.approx(300.0)
    # so does a wall's velocity (a lid at 40)
    lid = np.c_[np.arange(0.25, 10.0, 0.5), np.full(20, 12.0)]
    w.add_boundary(lid, velocity=(40.0, 0.0))
    assert w.sound_speed == pytest.approx(400.0)
    w.step()
    # fixed from the first step on
    w.add_fluid([[9.0, 4.25]], [[90.0, 0.0]])
    assert w.sound_speed == pytest.approx(400.0)
    # along the body acceleration, not along y: sideways gravity over a 4-wide block
    side = sloshy.SphWorld(gravity=(9.8, 0.0))
    side.add_fluid(sloshy.sample_lattice((1.0, 1.0), (4.0, 8.0), 0.5))
    assert side.sound_speed == pytest.approx(10 * np.sqrt(2 * 9.8 * 4.0))
    with pytest.raises(ValueError, match="sound_speed: must be given when gravity and body force"):
        sloshy.SphWorld(gravity=(0.0, 0.0))
    with pytest.raises(ValueError, match='sound_speed: must be "scene" or "seed"'):
        sloshy.SphWorld(sound_speed="fast")


@pytest.mark.parametrize(
    ("kernel", "ratio"), [("cubic_spline", 1.3), ("wendland_c2", 1.5), ("quintic_spline", 1.0)]
)
def test_given_only_the_spacing_h_is_the_kernels_recommended_ratio(kernel, ratio):
    w = sloshy.SphWorld(spacing=0.2, kernel=kernel)
    assert (w.h, w.spacing) == (pytest.approx(ratio * 0.2, rel=1e-15), 0.2)
    assert "x spacing, the kernel's recommended ratio" in w.describe()
    given = sloshy.SphWorld(spacing=0.2, h=0.3, kernel=kernel)
    assert given.h == 0.3 and "recommended ratio" not in given.describe()
    assert sloshy.SphWorld(kernel=kernel).h == 0.5  # neither: the seed's h, dx = h


def test_seed_defaults():
    w = sloshy.SphWorld()
    assert (w.h, w.spacing, w.rest_density, w.gravity) == (0.5, 0.5, 1000.0, (0.0, -9.8))
    assert (w.viscosity, w.gamma, w.dt, w.precision, w.domain) == (0.08, 7.0, 5e-4, "f64", None)
    # the seed's c0 = |g| / eta with eta = 0.01, as an option; k = rho0 c0^2 / gamma
    seed = sloshy.SphWorld(sound_speed="seed")
    assert (seed.sound_speed, seed.sound_speed_source) == (pytest.approx(980.0), "seed")
    assert seed.stiffness == pytest.approx(1000.0 * 980.0**2 / 7.0)
    assert sloshy.SphWorld(sound_speed=55.0).sound_speed_source == "given"
    # by default derived from the scene (DESIGN.md section 1): before any fluid as for a fluid
    # h high, 10 sqrt(2 |g| h)
    assert (w.sound_speed, w.sound_speed_source) == (pytest.approx(10 * np.sqrt(9.8)), "scene")
    # m0 = rho0 / sum_k W(|k| dx) over a full lattice (the cubic spline of DESIGN.md at
    # h = dx = 0.5), the seed's rho0 dx^2 = 250 as an option
    sigma = 10.0 / (7.0 * np.pi * 0.25)
    k = np.arange(-3, 4)
    q = np.hypot(*np.meshgrid(k, k)).ravel() * 0.5 / 0.5
    w_sum = (
        sigma
        * np.where(
            q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0)
        ).sum()
    )
    assert w.particle_mass == "lattice"
    assert w.mass == pytest.approx(1000.0 / w_sum, rel=1e-12)
    assert w.mass == pytest.approx(250.0 / 1.000864, rel=1e-5)  # the seed's lattice error
    assert sloshy.SphWorld(particle_mass="seed").mass == 250.0
    assert w.support_radius == pytest.approx(1.0)
    assert w.viscosity_form == "symmetric" and w.clamp_pressure is True
    assert (w.n_fluid, w.n_boundary, w.steps, w.time) == (0, 0, 0, 0.0)


@pytest.mark.parametrize("solver", ["wcsph", "delta_sph", "dfsph"])
def test_an_adaptive_steps_cap_is_derived_from_the_scene(solver):
    """Without dt, an adaptive step's cap is 0.4 h / U, the recommended acoustic limit at the
    scene's speed U = max(sqrt(2 |g| H), fastest particle), H the fluid's height plus dx (the
    U whose 10 x is the derived sound speed); re-derived as fluid is added, fixed from the
    first step; a given dt, a fixed step and set_dt keep theirs."""
    dx = 0.05
    w = sloshy.SphWorld(spacing=dx, solver=solver, time_step="adaptive")
    h = w.h
    assert (w.dt, w.dt_source) == (pytest.approx(0.4 * h / np.sqrt(2 * 9.8 * h)), "scene")
    w.add_fluid(sloshy.sample_lattice((0, 0), (1.0, 1.0), dx))  # 20 x 20: H = 0.95 + dx
    u = np.sqrt(2 * 9.8 * 1.0)
    assert w.dt == pytest.approx(0.4 * h / u, rel=1e-12)
    assert w.sound_speed == pytest.approx(10 * u, rel=1e-12)
    assert "derived from the scene: 0.4 h / U" in w.describe()
    # a faster particle than the free fall raises U
    w.add_fluid([[2.0, 0.0]], velocities=[[0.0, 3 * u]])
    assert w.dt == pytest.approx(0.4 * h / (3 * u), rel=1e-12)
    w.step()
    # the step took at most the cap; from the first step on it stays
    assert w.last_dt <= w.dt * (1 + 1e-12)
    cap = w.dt
    w.add_fluid([[3.0, 0.0]], velocities=[[0.0, 10 * u]])
    assert w.dt == cap and "fixed from the first step" in w.describe()
    given = sloshy.SphWorld(spacing=dx, solver=solver, time_step="adaptive", dt=1e-3)
    given.add_fluid(sloshy.sample_lattice((0, 0), (1.0, 1.0), dx))
    assert (given.dt, given.dt_source) == (1e-3, "given")
    fixed = sloshy.SphWorld(spacing=dx, solver=solver)
    fixed.add_fluid(sloshy.sample_lattice((0, 0), (1.0, 1.0), dx))
    assert (fixed.dt, fixed.dt_source) == (5e-4, "given")  # the seed's
    derived = sloshy.SphWorld(spacing=dx, solver=solver, time_step="adaptive")
    derived.dt = 2e-3
    derived.add_fluid(sloshy.sample_lattice((0, 0), (1.0, 1.0), dx))
    assert (derived.dt, derived.dt_source) == (2e-3, "given")
    # no body acceleration and nothing moving: no speed to derive it from, the seed's dt
    still = sloshy.SphWorld(spacing=dx, solver=solver, time_step="adaptive", gravity=(0, 0),
                            sound_speed=10.0, preflight="off")  # fmt: skip
    still.add_fluid(sloshy.sample_lattice((0, 0), (1.0, 1.0), dx))
    assert (still.dt, still.dt_source) == (5e-4, "scene")
    assert "the scene has no speed to derive it from" in still.describe()
    # a world rebuilt from its parameters takes the same cap, as given
    again = sloshy.SphWorld(**{k: v for k, v in w.parameters().items() if k != "threads"})
    assert (again.dt, again.dt_source) == (cap, "given")


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2", "quintic_spline"])
@pytest.mark.parametrize("h_over_dx", [1.0, 1.3, 1.5])
def test_a_lattice_at_rest_sums_to_rest_density(kernel, h_over_dx):
    # with the default mass, an interior particle of a lattice at rest has rho = rho0 to
    # round-off (the seed's mass leaves the kernel's lattice error, e.g. +0.086 % for the
    # cubic spline at h = dx)
    dx = 0.1
    for mass in ["lattice", "seed"]:
        w = sloshy.SphWorld(h=h_over_dx * dx, spacing=dx, gravity=(0, 0), sound_speed=10.0,
                            kernel=kernel, particle_mass=mass, preflight="off")  # fmt: skip
        w.add_fluid(sloshy.sample_lattice((0, 0), (3.0, 3.0), dx))
        inner = np.all(np.abs(w.positions - 1.5) < 0.5, axis=1)
        rho = w.densities[inner]
        assert np.ptp(rho) <= 1e-12 * 1000
        if mass == "lattice":
            assert rho == pytest.approx(1000.0, rel=1e-12)
        else:
            assert abs(rho[0] / 1000.0 - 1) > 1e-5  # every kernel's lattice error shows


def test_arguments_are_keyword_only():
    with pytest.raises(TypeError):
        sloshy.SphWorld(0.5)  # type: ignore[misc]


def test_arrays_have_contract_types_and_insertion_order():
    w = sloshy.SphWorld(domain=(0, 0, 10, 10))
    pts = np.array([[5.0, 5.0], [1.0, 1.0], [5.3, 5.0], [9.0, 2.0]])
    vel = np.array([[0.0, 1.0], [2.0, 0.0], [0.0, 0.0], [-1.0, -1.0]])
    idx = w.add_fluid(pts, vel)
    np.testing.assert_array_equal(idx, [0, 1, 2, 3])
    assert idx.dtype == np.int64
    np.testing.assert_array_equal(w.positions, pts)  # row k is particle k, whatever the grid
    np.testing.assert_array_equal(w.velocities, vel)
    for a, shape in [(w.positions, (4, 2)), (w.velocities, (4, 2)), (w.densities, (4,)),
                     (w.pressures, (4,))]:  # fmt: skip
        assert a.dtype == np.float64 and a.shape == shape
    b = w.add_boundary([[0.25, 0.25], [0.75, 0.25]])
    np.testing.assert_array_equal(b, [0, 1])
    np.testing.assert_array_equal(w.boundary_positions, [[0.25, 0.25], [0.75, 0.25]])
    assert w.boundary_densities.shape == (2,) and w.boundary_pressures.shape == (2,)
    np.testing.assert_array_equal(w.add_fluid([[3.0, 3.0]]), [4])
    assert w.n_fluid == 5 and w.n_boundary == 2


def test_returned_arrays_never_alias_the_world():
    w = sloshy.scenes.dam_break(res_x=12, res_y=10, fluid_width=4, fluid_height=4)
    before = [w.positions.copy(), w.densities.copy(), w.boundary_positions.copy()]
    for a in (w.positions, w.velocities, w.densities, w.pressures, w.boundary_positions,
              w.boundary_densities, w.boundary_pressures, w.linear_momentum()):  # fmt: skip
        a[...] = np.nan
    np.testing.assert_array_equal(w.positions, before[0])
    np.testing.assert_array_equal(w.densities, before[1])
    np.testing.assert_array_equal(w.boundary_positions, before[2])
    w.step(5)
    assert np.isfinite(w.positions).all()


def test_step_counts_time_and_dt_can_change():
    w = sloshy.SphWorld(gravity=(0, -1), viscosity=0.0)
    w.add_fluid([[0.0, 0.0]])
    w.step(0)
    assert w.steps == 0
    w.step()
    w.step(9)
    assert w.steps == 10 and w.time == pytest.approx(10 * 5e-4)
    w.dt = 1e-3
    w.step(10)
    assert w.steps == 20 and w.time == pytest.approx(10 * 5e-4 + 10 * 1e-3)


def test_lowering_dt_in_a_run_in_progress_rechecks_only_the_time_step():
    """The placement checks are for a scene's start: a run in progress whose particles have
    come close (as a splash brings them) goes on after dt is lowered, even with
    preflight="error"; a dt above the stability limit is still refused, and alone."""
    w = sloshy.SphWorld(preflight="error", gravity=(0.0, 0.0), sound_speed=30.0)
    w.add_fluid([[0.0, 0.0], [0.1, 0.0], [2.0, 0.0]])  # 0.2 dx apart: too close for a start
    assert [code for code, _ in w.check()] == ["close_particles"]
    with pytest.raises(sloshy.PreflightError):
        w.step()
    w.set_clock(100, 0.05)  # the same particles in a run in progress, as a checkpoint has them
    w.step()
    w.dt = 2.5e-4
    w.step()
    assert w.steps == 102
    w.dt = 1.0  # far above the acoustic limit 0.5 / 30
    with pytest.raises(sloshy.PreflightError) as e:
        w.step()
    assert [code for code, _ in e.value.findings] == ["dt_above_limit"]
    assert w.steps == 102
    # before the first step, a dt change re-runs every check
    v = sloshy.SphWorld(preflight="error")
    v.add_fluid([[0.0, 0.0], [0.1, 0.0]])
    v.dt = 1e-4
    with pytest.raises(sloshy.PreflightError, match="close"):
        v.step()


def test_describe_prints_numbers_without_round_off():
    lo, g = -(0.1 + 0.05), -(9.7 + 0.1)
    assert repr(lo) == "-0.15000000000000002" and repr(g) == "-9.799999999999999"
    w = sloshy.SphWorld(domain=(lo, 0.0, 20.0, 10.0), gravity=(0.0, g))
    w.add_fluid(sloshy.sample_lattice((1.0, 1.0), (2.0, 2.0), 0.5))
    text = w.describe()
    assert "domain: (-0.15, 0) .. (20, 10);" in text and "g = (0, -9.8)" in text
    assert "0.15000000000000002" not in text and "9.799999999999999" not in text


def test_import_sloshy_gives_its_submodules_and_errors():
    """After a plain `import sloshy` (a fresh interpreter), the submodules are attributes and
    SceneError is exported."""
    code = (
        "import sloshy; print(sloshy.io.read_frames.__module__, sloshy.checkpoint.load.__module__,"
        " sloshy.render.render.__module__, sloshy.sweep.configs.__module__,"
        " sloshy.dataset.make_dataset.__module__, sloshy.SceneError is sloshy.scenes.SceneError)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["sloshy.io", "sloshy.checkpoint", "sloshy.render",
                                  "sloshy.sweep", "sloshy.dataset", "True"]  # fmt: skip
    assert "SceneError" in sloshy.__all__ and issubclass(sloshy.SceneError, ValueError)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = sloshy.nope


def test_diagnostics_match_their_definitions():
    w = sloshy.SphWorld(gravity=(0, 0), sound_speed=10.0)
    v = np.array([[1.0, 2.0], [-3.0, 0.5], [0.0, 0.0]])
    w.add_fluid([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]], v)
    m = w.mass
    assert w.total_mass() == 3 * m
    assert w.kinetic_energy() == pytest.approx(0.5 * m * np.sum(v**2))
    np.testing.assert_allclose(w.linear_momentum(), m * v.sum(axis=0))
    # three isolated particles: rho = m0 W(0) = m0 10 / (7 pi h^2)
    np.testing.assert_allclose(w.densities, m * 10 / (7 * np.pi * 0.25))
    assert w.max_density_error() == pytest.approx(m * 10 / (7 * np.pi * 0.25) / 1000.0 - 1)


def test_f32_world_reports_float64_arrays():
    w = sloshy.SphWorld(precision="f32")
    w.add_fluid([[0.1, 0.2]])
    assert w.precision == "f32"
    assert w.positions.dtype == np.float64
    assert w.positions[0, 0] == np.float32(0.1)  # stored in f32, reported exactly


def test_repr_names_the_world():
    r = repr(sloshy.scenes.dam_break(res_x=12, res_y=10, fluid_width=4, fluid_height=4))
    assert r.startswith("SphWorld(n_fluid=64, n_boundary=")


def test_threads_option():
    assert sloshy.SphWorld().threads is None
    assert sloshy.SphWorld(threads=1).threads == 1
