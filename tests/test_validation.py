"""Validation cases (sloshy.validation) at coarse resolution, with their tolerances, and
convergence: the error must fall when the resolution doubles, so that a loss of accuracy fails
even where a single-resolution tolerance would still pass. Fine resolutions are marked slow."""

from __future__ import annotations

import functools
import subprocess
import sys

import numpy as np
import pytest

from sloshy import validation
from sloshy.validation import analytic


def test_poiseuille_series_solves_the_start_up_problem():
    # independent check of the reference: u(y, 0) = 0, u(0, t) = u(L, t) = 0, the steady
    # profile at late times, and u_t = nu u_yy + F by finite differences
    y = np.linspace(0, 1, 201)
    f, nu = 8.0, 1.0
    assert np.abs(analytic.poiseuille_startup(y, 0.0, 1.0, f, nu)).max() < 1e-4
    steady = f / (2 * nu) * y * (1 - y)
    np.testing.assert_allclose(analytic.poiseuille_startup(y, 5.0, 1.0, f, nu), steady, atol=1e-12)
    t, dt, dy = 0.05, 1e-6, y[1] - y[0]
    u = analytic.poiseuille_startup(y, t, 1.0, f, nu)

    def u_at(time):
        return analytic.poiseuille_startup(y, time, 1.0, f, nu)

    u_t = (u_at(t + dt) - u_at(t - dt)) / (2 * dt)
    u_yy = (u[2:] - 2 * u[1:-1] + u[:-2]) / dy**2
    np.testing.assert_allclose(u_t[1:-1], nu * u_yy + f, atol=1e-3 * f)


def test_couette_series_solves_the_start_up_problem():
    y = np.linspace(0, 1, 201)
    u0 = analytic.couette_startup(y[:-1], 0.0, 1.0, 1.0, 1.0)  # the plate is moving at y = L
    assert np.abs(u0[5:-5]).max() < 2e-2  # Gibbs wiggles of the truncated series aside
    np.testing.assert_allclose(analytic.couette_startup(y, 5.0, 1.0, 1.0, 1.0), y, atol=1e-12)


def test_reference_data_loads_with_the_published_values():
    g = validation.cases.ghia()
    assert g[100]["u"].shape == (17, 2) and g[400]["v"].shape == (17, 2)
    assert g[100]["u"][g[100]["u"][:, 0] == 0.5][0, 1] == -0.20581  # Table I, Re = 100
    mm = validation.cases.martin_moyce()
    assert mm["square"]["front"].shape == (20, 2) and mm["1x2_a2.25"]["front"].shape == (15, 2)
    b = validation.cases.buchner()
    assert b.shape == (98, 2) and (np.diff(b[:, 0]) >= 0).all()
    assert b[b[:, 0] == 2.77411][0, 1] == 0.68698  # the first impact's peak, 0.69 rho0 g H
    for k, rows in zip(range(1, 5), (340, 431, 495, 496), strict=True):
        d = validation.cases.de_courcy(k)
        assert d.shape == (rows, 2) and (np.diff(d[:, 0]) >= 0).all()
    # the sensors rank by height: the later pressure is highest at the wall foot
    late = [float(np.interp(4.0, *validation.cases.de_courcy(k).T)) for k in range(1, 5)]
    assert late == sorted(late, reverse=True), late


#: Cases whose criterion is not met yet: a known defect each, not a tolerance to loosen.
KNOWN_MISSES: dict[str, str] = {}


def _cases() -> list:
    return [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN_MISSES[n]))
        if n in KNOWN_MISSES
        else n
        for n in validation.CASES
    ]


@functools.cache
def _result(name: str, resolution: int) -> validation.CaseResult:
    """One run of a case at a resolution, shared by the tests that read it (runs are
    deterministic)."""
    return validation.CASES[name][0](resolution=resolution)


@pytest.mark.parametrize("name", _cases())
def test_case_meets_its_tolerance_at_coarse_resolution(name):
    r = _result(name, validation.CASES[name][1])
    assert np.isfinite(r.error)
    assert r.error <= r.tolerance, f"{r.label}: {r.error:.4g} > {r.tolerance:.3g}"
    assert r.n_fluid > 0 and r.steps > 0 and r.wall_time > 0


@pytest.mark.parametrize("fine", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_impact_pressure_meets_the_experiment_as_converged_simulations_do(fine):
    """The impact case (its error is against De Courcy et al.'s converged traces) also against
    Buchner's experiment at his sensor: no further from it than converged simulations are
    (cases.IMPACT_EXPERIMENT_TOL), with a trace there no noisier than an independent code's at
    the same resolution (cases.IMPACT_NOISE), and the front at the wall foot when theirs is:
    De Courcy et al.'s P1 first reads 0.3 rho0 g H at T = 2.36, within a tenth (the case's
    samples are 0.01 apart, the digitised reference's steep rise spans 2.36-2.41)."""
    from sloshy.validation import cases

    _, coarse, fine_res = validation.CASES["dam_break_impact"]
    n = fine_res if fine else coarse
    r = _result("dam_break_impact", n)
    d = r.details
    assert d["experiment"] <= cases.IMPACT_EXPERIMENT_TOL, d
    assert d["noise"][-1] <= cases._tolerance(cases.IMPACT_NOISE, n), d
    assert abs(d["arrival"] - 2.36) < 0.1, d


def test_hydrostatic_bottom_pressure_does_not_drift():
    r = validation.hydrostatic(resolution=10)
    # over five time units of rest, the bottom pressure moves by less than 1 % of rho0 g H
    assert abs(r.details["bottom_pressure_drift"]) < 0.01


def test_dam_break_residual_height_matches_martin_moyce():
    r = validation.dam_break("square", resolution=15)
    assert r.details["height_error"] < 0.05  # measured 0.020 (eta, units of n^2 a)


@pytest.mark.parametrize(
    ("name", "factor"), [("hydrostatic", 1.6), ("poiseuille", 2.5), ("couette", 2.5)]
)
def test_error_falls_when_the_resolution_doubles(name, factor):
    # measured ratios at 10 -> 20: hydrostatic 2.1, Poiseuille 4.0, Couette 3.7
    fn = validation.CASES[name][0]
    coarse, fine = fn(resolution=10), fn(resolution=20)
    assert fine.error * factor < coarse.error, f"{coarse.error:.4g} -> {fine.error:.4g}"


@pytest.mark.slow
@pytest.mark.parametrize("name", _cases())
def test_case_meets_its_tolerance_at_fine_resolution(name):
    r = _result(name, validation.CASES[name][2])
    assert r.error <= r.tolerance, f"{r.label}: {r.error:.4g} > {r.tolerance:.3g}"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hydrostatic", "poiseuille", "couette"])
def test_error_keeps_falling_at_40(name):
    fn = validation.CASES[name][0]
    assert fn(resolution=40).error < fn(resolution=20).error


def test_command_prints_the_table_and_writes_plots(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- validation:start -->\nold\n<!-- validation:end -->\nrest\n")
    out = subprocess.run(
        [sys.executable, "-m", "sloshy.validation", "--cases", "poiseuille", "couette",
         "--out", str(tmp_path / "plots"), "--readme", str(readme)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (
        "| Poiseuille start-up | 10 |" in out.stdout and "| Couette start-up | 10 |" in out.stdout
    )
    for case in ("poiseuille", "couette"):
        png = tmp_path / "plots" / f"{case}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    text = readme.read_text()
    assert "old" not in text and text.startswith("intro\n") and text.endswith("rest\n")
    assert "![Poiseuille start-up](plots/poiseuille.png)" in text


@pytest.mark.parametrize(
    "resolution", [20, pytest.param(40, marks=pytest.mark.slow)], ids=["20", "40"]
)
def test_a_free_slip_front_keeps_martin_and_moyces_late_speed(resolution):
    """The 1 x 2 front's late speed dZ/dT (T >= 4; experiment 1.715) with free-slip walls:
    within 10 % of the experiment, whose real floor has a friction no model here represents
    (the no-slip floor at the case's viscosity trails: validation.cases.dam_break). From 20
    particles across the column: at 10 the late front is a tongue one particle thick, and
    since the Adami walls' normal impedance (docs/solvers.md) damps its bouncing it reaches
    1.511 (1.686 at 20, 1.795 at 40; without it 1.855, 1.824, 1.846, the front's position
    error 0.48, 0.68, 0.76 against 0.33, 0.25, 0.54 now)."""
    with validation.settings(wall_slip="free-slip"):
        r = validation.dam_break("1x2", resolution=resolution)
    assert r.details["late_front_speed"] == pytest.approx(1.715, rel=0.10)
