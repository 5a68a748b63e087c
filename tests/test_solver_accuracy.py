"""Accuracy of the alternative solvers against the validation references (analytical solutions
and published data), at the cases' coarse resolutions and with the cases' own tolerances,
each justified in its case's docstring (sloshy.validation.cases) independently of any
solver: a solver the library offers must meet what WCSPH meets, or refuse the case."""

from __future__ import annotations

import pytest

import sloshy
from sloshy import validation

CASES = {
    "hydrostatic": lambda: validation.hydrostatic(10),
    "poiseuille": lambda: validation.poiseuille(10),
    "dam_break_square": lambda: validation.dam_break("square", 15),
    "cavity_re100": lambda: validation.cavity(100, 20),
}


@pytest.mark.parametrize("case", list(CASES))
def test_delta_sph_meets_each_case_tolerance(case):
    with validation.settings(solver="delta_sph"):
        r = CASES[case]()
    assert r.error <= r.tolerance, f"{r.label}: {r.error:.4g} > {r.tolerance:.3g}"


@pytest.mark.parametrize("case", ["hydrostatic", "dam_break_square"])
def test_dfsph_meets_each_case_tolerance(case):
    with validation.settings(solver="dfsph", time_step="adaptive"):
        r = CASES[case]()
    assert r.error <= r.tolerance, f"{r.label}: {r.error:.4g} > {r.tolerance:.3g}"


@pytest.mark.parametrize("case", ["poiseuille", "cavity_re100"])
def test_dfsph_refuses_the_cases_that_ask_for_tension(case):
    # the channel and the cavity run with clamp_pressure=False; DFSPH's pressures are >= 0
    with validation.settings(solver="dfsph", time_step="adaptive", preflight="error"):
        with pytest.raises(sloshy.PreflightError) as err:
            CASES[case]()
    assert [code for code, _ in err.value.findings] == ["dfsph_tension"]
