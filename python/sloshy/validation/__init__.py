"""Validation cases: sloshy against analytical solutions and published data.

Each case builds its scene at a given resolution, runs it, and returns a :class:`CaseResult`
with the error against the reference, the tolerance that resolution is held to, and what it
cost. ``python -m sloshy.validation`` runs them all, prints the table and writes one plot per
case.

    from sloshy import validation
    r = validation.poiseuille(resolution=20)
    print(r.error, r.tolerance, r.passed, r.wall_time)

The cases and their references:

- ``hydrostatic``: a tank at rest, pressure profile against rho0 g (H - y), and the drift of the
  bottom pressure over a long run (analytical);
- ``dam_break``: surge front and residual column height against Martin & Moyce (1952), for
  the square column and the 1 x 2 column (experiments, data/martin_moyce1952.csv);
- ``poiseuille`` and ``couette``: start-up flows against the series solutions of Morris, Fox &
  Zhu (1997) at five times (analytical);
- ``cavity``: lid-driven cavity at Re = 100 and 400 against the centreline tables of Ghia,
  Ghia & Shin (1982) (data/ghia1982.csv);
- ``taylor_green``: kinetic-energy decay at Re = 100 against exp(-16 pi^2 t / Re) (analytical).

``with validation.settings(solver="dfsph", kernel="wendland_c2"): ...`` runs any case with other
SphWorld arguments (what :mod:`sloshy.tradeoff` sweeps).
"""

from __future__ import annotations

from .cases import (
    CASES,
    CaseResult,
    cavity,
    couette,
    dam_break,
    hydrostatic,
    poiseuille,
    run_all,
    settings,
    taylor_green,
)

__all__ = [
    "CASES",
    "CaseResult",
    "cavity",
    "couette",
    "dam_break",
    "hydrostatic",
    "poiseuille",
    "run_all",
    "settings",
    "taylor_green",
]
