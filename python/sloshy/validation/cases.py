"""The validation cases. Each builds its scene, runs it and returns a :class:`CaseResult`.

All cases are dimensionless (rho0 = 1, lengths in units of the case's length scale) and use the
same numerical setup unless said otherwise: cubic spline with h = 1.3 dx (about 20 neighbours;
the seed's h = dx has only 8, which limits accuracy to a few per cent in the viscous cases),
three wall layers (covering the support radius 2.6 dx), the Adami et al. (2012) wall model,
c0 = 10 times the case's velocity scale (density variations near 1 %), and a time step of a
quarter of the acoustic CFL limit, h / (4 c0), capped by the viscous limit 0.125 h^2 / nu.
"""

from __future__ import annotations

import contextlib
import csv
import math
import time
from collections.abc import Iterator, Mapping
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .._core import SphWorld, sample_box_walls, sample_lattice
from . import analytic

DATA = Path(__file__).parent / "data"
H_OVER_DX = 1.3
WALL_LAYERS = 3

#: SphWorld arguments that override the cases' own in the current context (see
#: :func:`settings`): a read-only mapping, which each ``with settings(...)`` replaces for its
#: block (and its token puts back), so no case run can change another's.
_OVERRIDES: ContextVar[Mapping[str, Any]] = ContextVar(
    "sloshy_validation_overrides", default=MappingProxyType({})
)
#: Smoothing length per kernel, relative to the cubic spline's: the Wendland C2 kernel needs
#: h >= 1.5 dx for a lattice-sum error under 1 % (3.8 % at h = dx, 1.05 % at 1.3 dx: the
#: kernel tests), the quintic spline (support 3h) is used at h = dx (Morris et al. 1997). Both
#: then reach 3 dx, which the three wall layers cover.
_H_FACTOR = {"cubic_spline": 1.0, "wendland_c2": 1.5 / 1.3, "quintic_spline": 1.0 / 1.3}
#: An adaptive time step may grow to this multiple of the case's fixed one.
ADAPTIVE_CAP = 50.0


@contextlib.contextmanager
def settings(**overrides: Any) -> Iterator[None]:
    """Runs the cases inside the block with these SphWorld arguments overriding the cases'
    own: solver, kernel (h is rescaled per kernel, see _H_FACTOR), precision, time_step
    (adaptive: the case's dt becomes a cap of ADAPTIVE_CAP times it), viscosity_form,
    wall_model, ... Used by :mod:`sloshy.tradeoff`. The overrides are a context variable: they
    hold for the code run inside the block in this thread (or in a copied context), not for
    threads started in it.

        with settings(solver="delta_sph", kernel="wendland_c2"):
            r = poiseuille(20)
    """
    token = _OVERRIDES.set(MappingProxyType(dict(overrides)))
    try:
        yield
    finally:
        _OVERRIDES.reset(token)


def _h(dx: float, ratio: float = H_OVER_DX) -> float:
    """The smoothing length for spacing dx: ratio dx for the cubic spline, rescaled for the
    kernel in use."""
    return ratio * dx * _H_FACTOR[_OVERRIDES.get().get("kernel", "cubic_spline")]


def _world(**kwargs: Any) -> SphWorld:
    """SphWorld(**kwargs) with the active :func:`settings` applied."""
    params = {**kwargs, **_OVERRIDES.get()}
    if params.get("time_step") == "adaptive":
        params["dt"] = ADAPTIVE_CAP * kwargs["dt"]
    return SphWorld(**params)


class _Run:
    """A case's world as it runs, and the largest density error seen at the case's sampling
    times: kept with the world, not in a table keyed by id(world) (ids are reused)."""

    def __init__(self, world: SphWorld):
        self.world = world
        self.peak_density_error = 0.0

    def until(self, until: float) -> None:
        """Advances to `until` (a fixed dt: whole steps, at least one; adaptive: equal steps
        that land on it) and records the density error."""
        world = self.world
        if world.step_until(until) == 0 and world.time < until:
            world.step(1)  # less than half a step was left: the caller's loop must still advance
        self.peak_density_error = max(self.peak_density_error, world.max_density_error())

    def max_density_error(self) -> float:
        """The largest density error seen while the case ran (and now)."""
        return max(self.peak_density_error, self.world.max_density_error())


@dataclass
class CaseResult:
    """The outcome of one validation case at one resolution."""

    case: str
    label: str
    resolution: int
    error: float
    tolerance: float
    metric: str
    n_fluid: int
    n_boundary: int
    steps: int
    wall_time: float
    details: dict[str, Any] = field(default_factory=dict)
    series: dict[str, Any] = field(default_factory=dict)
    #: Largest max_i (rho_i / rho0 - 1) at the case's sampling times.
    max_density_error: float = float("nan")

    @property
    def passed(self) -> bool:
        """Whether the error is within the tolerance held for this resolution."""
        return bool(self.error <= self.tolerance)

    def row(self) -> dict[str, Any]:
        """The table row of this result."""
        return {
            "case": self.label,
            "resolution": self.resolution,
            "particles": self.n_fluid,
            "error": self.error,
            "tolerance": self.tolerance,
            "metric": self.metric,
            "steps": self.steps,
            "wall_s": self.wall_time,
            "passed": self.passed,
        }


def _tolerance(table: dict[int, float], resolution: int) -> float:
    """The tolerance of the finest tabulated resolution not above `resolution`."""
    keys = sorted(k for k in table if k <= resolution)
    return table[keys[-1]] if keys else table[min(table)]


def _time_step(h: float, c0: float, nu: float) -> float:
    dt = 0.25 * h / c0
    if nu > 0:
        dt = min(dt, 0.125 * h * h / nu)
    return dt


def _rows(lo: float, n: int, dx: float) -> np.ndarray:
    return lo + (np.arange(n) + 0.5) * dx


def _grid(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    x, y = np.meshgrid(xs, ys)
    return np.stack([x.ravel(), y.ravel()], axis=1)


def _channel(resolution: int, nu: float, c0: float, **params: Any):
    """A periodic channel between walls at y = 0 and y = 1 (the wall faces), at rest."""
    n = resolution
    dx = 1.0 / n
    h = _h(dx)
    nxp = max(10, math.ceil(3.05 * 2 * h / dx))  # the period holds >= 3 support radii
    length = nxp * dx
    m = WALL_LAYERS * dx
    world = _world(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, 0.0),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(0.0, -m, length, 1.0 + m),
        periodic=(True, False),
        wall_model="adami",
        clamp_pressure=False,
        **params,
    )
    xs = _rows(0.0, nxp, dx)
    below = _grid(xs, -(np.arange(WALL_LAYERS) + 0.5) * dx)
    above = _grid(xs, 1.0 + (np.arange(WALL_LAYERS) + 0.5) * dx)
    return world, dx, xs, below, above


def _profile(world: SphWorld, dx: float, n: int) -> np.ndarray:
    """Mean x-velocity of the fluid in each of the n particle rows of the channel."""
    x, v = world.positions, world.velocities
    row = np.clip((x[:, 1] / dx).astype(int), 0, n - 1)
    return np.bincount(row, weights=v[:, 0], minlength=n) / np.maximum(
        np.bincount(row, minlength=n), 1
    )


# --------------------------------------------------------------------------- hydrostatic

HYDROSTATIC_TOL = {
    "adami": {10: 0.07, 20: 0.035, 40: 0.02},
    "summation": {10: 0.10, 20: 0.04, 40: 0.03},
}


def hydrostatic(resolution: int = 20, wall_model: str = "adami", t_end: float = 10.0) -> CaseResult:
    """A 1 x 1 column of fluid at rest in a tank, gravity 1 ramped in over 2 time units; the
    pressure profile, time-averaged over the last time unit, against rho0 g (H - y), and the
    drift of the bottom pressure from t = 5 to t_end.

    Error: RMS over rows of (p - rho0 g (H - y)) / (rho0 g H). Tolerance: summation density
    leaves the top rows short of neighbours (their pressure is clamped at 0) and the walls'
    first layer sits half a spacing below the floor: both O(dx); measured (Adami walls) 4.9 %,
    2.3 % and 1.1 % at 10, 20 and 40 rows, held to 7, 3.5 and 2 %.
    """
    n = resolution
    dx = 1.0 / n
    h = _h(dx)
    c0, nu, g = 10.0, 0.05, 1.0
    m = WALL_LAYERS * dx
    world = _world(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, -g),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(-m, -m, 1.0 + m, 3.0),
        wall_model=wall_model,
        ramp_time=2.0,
    )
    world.add_boundary(sample_box_walls((-m, -m), (1.0 + 2 * m, 3.0 + m), dx, WALL_LAYERS))
    world.add_fluid(sample_lattice((0.0, 0.0), (1.0, 1.0), dx))
    run = _Run(world)
    start = time.perf_counter()
    bottom = []
    sums = np.zeros(n)
    counts = np.zeros(n)
    while world.time < t_end - 1e-9:
        run.until(min(t_end, world.time + 0.25))
        x, p = world.positions, world.pressures
        row = np.clip((x[:, 1] / dx).astype(int), 0, n - 1)
        if world.time >= 5.0 - 1e-9:
            bottom.append((world.time, float(p[row == 0].mean())))
        if world.time >= t_end - 1.0 - 1e-9:
            sums += np.bincount(row, weights=p, minlength=n)
            counts += np.bincount(row, minlength=n)
    wall = time.perf_counter() - start
    y = _rows(0.0, n, dx)
    p_sim = sums / np.maximum(counts, 1)
    p_ref = analytic.hydrostatic_pressure(y, 1.0, 1.0, g)
    err = float(np.sqrt(np.mean((p_sim - p_ref) ** 2)))
    t_b, p_b = np.array(bottom).T
    drift = float((p_b[-1] - p_b[0]) / (g * 1.0))
    return CaseResult(
        case="hydrostatic" if wall_model == "adami" else f"hydrostatic_{wall_model}",
        label=f"hydrostatic tank ({wall_model} walls)",
        resolution=n,
        error=err,
        tolerance=_tolerance(HYDROSTATIC_TOL[wall_model], n),
        metric="RMS (p - rho0 g (H - y)) / (rho0 g H)",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details={
            "bottom_pressure_drift": drift,
            "drift_window": (float(t_b[0]), float(t_b[-1])),
            "bottom_pressure_expected": float(p_ref[0]),
            "bottom_pressure": float(p_sim[0]),
        },
        series={"y": y, "p_sim": p_sim, "p_ref": p_ref, "t_bottom": t_b, "p_bottom": p_b},
    )


# --------------------------------------------------------------------------- dam break


def martin_moyce() -> dict[str, dict[str, np.ndarray]]:
    """The Martin & Moyce (1952) data: {case: {quantity: (T, value) array}}."""
    out: dict[str, dict[str, list[tuple[float, float]]]] = {}
    with (DATA / "martin_moyce1952.csv").open() as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        for r in rows:
            out.setdefault(r["case"], {}).setdefault(r["quantity"], []).append(
                (float(r["T"]), float(r["value"]))
            )
    return {c: {q: np.array(v) for q, v in d.items()} for c, d in out.items()}


DAM_BREAK_TOL = {"square": {15: 0.25, 30: 0.25}, "1x2": {10: 0.8, 20: 0.8}}


def dam_break(column: str = "square", resolution: int = 20) -> CaseResult:
    """Collapse of a column of width a and height n^2 a (n^2 = 1: "square", n^2 = 2: "1x2")
    on a horizontal floor, against Martin & Moyce (1952): surge front Z = z / a and (square
    column) residual height eta = h / (n^2 a) at the back wall, against T = n t sqrt(g / a).

    Error: mean |Z_sim - Z_exp| over the experimental points. Tolerance: two physical gaps
    that resolution does not close. Early on the simulated front leads: the experiments' gate
    took time to open. Late in the 1 x 2 run the simulated front trails (Z = 12.2 against 14.0
    at T = 9.2 with 20 particles per width). Measured: square 0.075 and 0.125 a at 15 and 30
    particles per width (held to 0.25); 1 x 2 0.53 and 0.40 a at 10 and 20 (held to 0.8).

    Why the 1 x 2 front trails late, and more resolution does not help: friction of the no-slip
    floor with this viscosity (nu = 1e-3 a sqrt(g a), a Reynolds number of 1000; the water of
    the experiment had about 4e4), whose boundary layer, sqrt(nu t) ~ 0.1 a by T = 9, is as
    deep as the tongue. Measured with the late front speed dZ/dT (least squares over the
    experiment's points at T >= 4; experiment 1.715), WCSPH, Adami walls:

        no-slip, nu = 3e-3:          0.95     (20 particles per width)
        no-slip, nu = 1e-3:          1.43     (20), 1.27 (40): resolution resolves the
                                              boundary layer better, and the front slows more
        no-slip, nu = 1e-4:          1.725    (20)
        free-slip, nu = 1e-3:        1.833    (20), 1.847 (40): converged, 7 % above the
                                              experiment, whose real floor has friction
        summation walls, no-slip:    1.42     (20): the wall model is not the cause
        no pressure clamp:           diverges at t = 1.38 (tensile instability), not testable

    The case keeps the no-slip floor and nu = 1e-3 (its tolerance says what that costs);
    details["late_front_speed"] reports the speed. For a dam break whose front matters, use
    free-slip walls or a smaller viscosity.
    """
    if column not in ("square", "1x2"):
        raise ValueError(f'column: must be "square" or "1x2", got {column!r}')
    n2 = 1.0 if column == "square" else 2.0
    n = resolution
    dx = 1.0 / n
    h = _h(dx)
    g = 1.0
    height = n2
    c0 = 10.0 * math.sqrt(2 * g * height)
    nu = 1e-3
    data = martin_moyce()
    fronts = data["square"]["front"] if column == "square" else data["1x2_a2.25"]["front"]
    T_end = float(fronts[:, 0].max())
    t_scale = math.sqrt(n2) * math.sqrt(g / 1.0)  # T = n t sqrt(g/a)
    length = math.ceil(float(fronts[:, 1].max()) + 1.0)
    m = WALL_LAYERS * dx
    world = _world(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, -g),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(-m, -m, length + m, 3.0 * height),
        wall_model="adami",
    )
    world.add_boundary(
        sample_box_walls((-m, -m), (length + 2 * m, 3.0 * height + m), dx, WALL_LAYERS)
    )
    world.add_fluid(sample_lattice((0.0, 0.0), (1.0, height), dx))
    run = _Run(world)
    start = time.perf_counter()
    T, Z, eta = [], [], []
    while world.time * t_scale < T_end:
        run.until(world.time + 0.02 / t_scale)
        x = world.positions
        T.append(world.time * t_scale)
        Z.append(float(x[:, 0].max()))
        near_wall = x[x[:, 0] < 2 * dx]
        eta.append(float(near_wall[:, 1].max() + 0.5 * dx) / height if len(near_wall) else 0.0)
    wall = time.perf_counter() - start
    T, Z, eta = np.array(T), np.array(Z) + 0.5 * dx, np.array(eta)
    front_err = float(np.mean(np.abs(np.interp(fronts[:, 0], T, Z) - fronts[:, 1])))
    late = fronts[:, 0] >= 4.0  # the 1 x 2 column's late phase (the square's ends at T = 3)
    late_speed = (
        float(np.polyfit(fronts[late, 0], np.interp(fronts[late, 0], T, Z), 1)[0])
        if late.sum() >= 2
        else math.nan
    )
    details: dict[str, Any] = {"front_error": front_err, "late_front_speed": late_speed}
    series: dict[str, Any] = {"T": T, "Z": Z, "eta": eta, "front_exp": fronts}
    if column == "square":
        heights = data["square"]["height"]
        inside = heights[:, 0] <= T_end
        details["height_error"] = float(
            np.mean(np.abs(np.interp(heights[inside, 0], T, eta) - heights[inside, 1]))
        )
        series["height_exp"] = heights
    return CaseResult(
        case=f"dam_break_{column}",
        label=f"dam break, {'square' if column == 'square' else '1 x 2'} column",
        resolution=n,
        error=front_err,
        tolerance=_tolerance(DAM_BREAK_TOL[column], n),
        metric="mean abs(Z - Z_exp), front, units of a",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details=details,
        series=series,
    )


def _trace(name: str) -> np.ndarray:
    """A (T, p / (rho0 g H)) trace from the data file `name` (see its header), sorted by T."""
    with (DATA / name).open() as f:
        rows = [line for line in f if not line.startswith("#")]
    a = np.loadtxt(rows[1:], delimiter=",")
    return a[np.argsort(a[:, 0], kind="stable")]


def buchner() -> np.ndarray:
    """Buchner's (2002) pressure at his sensor P1, 160 mm above the floor of the 600 mm column
    (y = 0.267 H): (T, p / (rho0 g H)) rows (see the data file)."""
    return _trace("buchner2002_p1.csv")


def de_courcy(sensor: int) -> np.ndarray:
    """De Courcy et al.'s (2024) converged delta-SPH pressure (H / dx = 400) at their wall
    sensor P1-P4 (:data:`IMPACT_SENSORS`): (T, p / (rho0 g H)) rows (see the data files)."""
    return _trace(f"decourcy2024_p{sensor}.csv")


#: The impact case's wall sensors, De Courcy et al.'s (2024) P1-P4: centres 6, 30, 60 and 160 mm
#: above the floor of the 600 mm column, in units of H; each reads the mean over its 8.4 mm face.
#: P4 is at the height of Buchner's (2002) sensor, the experiment's one trace here.
IMPACT_SENSORS = (6.0 / 600.0, 30.0 / 600.0, 60.0 / 600.0, 160.0 / 600.0)
IMPACT_FACE = 8.4 / 600.0
#: The window the traces are compared over (T = t sqrt(g / H)), sampled every 0.01: from before
#: the front's arrival (T about 2.4) to the end of De Courcy et al.'s traces.
IMPACT_WINDOW = (2.0, 7.0)
#: The case's criterion: the mean over the four sensors of mean |p - p_ref| / (rho0 g H) against
#: De Courcy et al.'s converged traces, at most what an independent code reaches at the same
#: resolution: TrixiParticles.jl's published reference runs of this set-up (its
#: validation/dam_break_2d/validation_reference_wcsph_{40,80}.json: weakly compressible SPH
#: with Molteni-Colagrossi density diffusion, delta = 0.1, Adami walls, Wendland C2 at h = 2 dx,
#: c0 = 20 sqrt(g H)), measured by this module's :func:`trace_error` (their sensors are these
#: faces too). Not a number read off our runs.
IMPACT_TOL = {40: 0.122, 80: 0.099}
#: How far converged simulations are from Buchner's trace at his sensor, by the same measure:
#: De Courcy et al.'s P4 0.230, TrixiParticles' H / dx = 400 run 0.223 (the experiment rises
#: to 0.6 rho0 g H by T = 2.7, both simulations reach it only after T = 5; Adami et al. 2012
#: lowered their numerical sensor for it, citing the measurement uncertainties Greco 2001
#: reported). The case asks no more of sloshy than of them: its experiment error at most the
#: better of the two.
IMPACT_EXPERIMENT_TOL = 0.223
#: The trace noise (rms of p minus its running median over 0.05 in T, after T = 2.6) of
#: TrixiParticles' reference runs at Buchner's sensor (P4): 0.039 at H / dx = 40, 0.065 at 80.
#: Their probes average over twice the kernel's radius, ours over the kernel's.
IMPACT_NOISE = {40: 0.039, 80: 0.065}
#: The plateau window: after the first impact, before the returning jet's (T about 5.8).
IMPACT_PLATEAU = (3.0, 5.3)


def trace_error(T: np.ndarray, p: np.ndarray, ref: np.ndarray) -> float:
    """mean |p(T_k) - p_ref(T_k)| over T_k in :data:`IMPACT_WINDOW` every 0.01, both traces
    interpolated linearly (a digitised reference doubles back where it is steep: its points
    are taken in order of T)."""
    lo, hi = IMPACT_WINDOW
    Tk = np.arange(round((hi - lo) / 0.01) + 1) * 0.01 + lo
    return float(np.mean(np.abs(np.interp(Tk, T, p) - np.interp(Tk, ref[:, 0], ref[:, 1]))))


def trace_noise(T: np.ndarray, p: np.ndarray, after: float = 2.6) -> float:
    """rms of p minus its running median over five samples (0.05 in T at the case's sampling),
    over the samples at T >= `after` (the front reaches the wall at about 2.4)."""
    k = np.arange(2, len(p) - 2)
    median = np.median(np.stack([p[k + d] for d in range(-2, 3)]), axis=0)
    late = T[k] >= after
    return float(np.sqrt(np.mean((p[k][late] - median[late]) ** 2))) if late.any() else 0.0


def dam_break_impact(resolution: int = 40) -> CaseResult:
    """A dam break against the far wall with wall pressure sensors, in the set-up of Marrone et
    al. (2011) for Buchner's (2002) experiment: a column H high and 2H long at one end of a tank
    5.366 H long (3 H high, closed), sampled with SphWorld.sample every 0.01 in
    T = t sqrt(g / H) at De Courcy et al.'s (2024) four sensors on the far wall
    (:data:`IMPACT_SENSORS`, 0.01 to 0.267 H above the floor, each the mean of five points over
    its face). The numerical set-up is that of the published runs compared with: c0 = 20
    sqrt(g H) (Marrone et al.: as good as 40 sqrt(g H)), the Wendland C2 kernel at h = 2 dx with
    four wall layers, free-slip Adami walls, delta-SPH, the laminar viscosity nu = alpha h c0 /
    8 with their artificial-viscosity alpha = 0.02 (the 2D equivalence of Monaghan 2005, Rep.
    Prog. Phys. 68, 1703). The cubic spline at h = 1.3 dx gives a pressure field 2-3x noisier
    (measured at H / dx = 40, the sensor at 0.01 H: rms noise 0.45 against 0.19 rho0 g H; 0.35
    against 0.13 with the interpolant taken over 8 dx, so it is the field, not the probe).

    Error: the mean over the sensors of :func:`trace_error` against De Courcy et al.'s
    converged traces (H / dx = 400), held to :data:`IMPACT_TOL`. Details: `experiment`, the
    trace error at P4 against Buchner's experiment (held to :data:`IMPACT_EXPERIMENT_TOL`,
    what converged simulations reach); `errors`, each sensor's; `noise`, each sensor's
    :func:`trace_noise` (P4's held to :data:`IMPACT_NOISE`); `arrival`, when P1 first reads
    above 0.3 rho0 g H; `plateau`, P4's mean over :data:`IMPACT_PLATEAU` (experiment 0.55).

    This case used to compare the pressure 0.01 H above the floor with Buchner's trace, which
    was taken 0.267 H up: it read twice the experiment's plateau (1.05 against 0.55) where it
    agreed with De Courcy et al.'s simulation at that height.
    """
    n = resolution
    H, g, rho0 = 1.0, 1.0, 1.0
    dx = H / n
    kernel = _OVERRIDES.get().get("kernel", "wendland_c2")
    h = 2.0 * dx * _H_FACTOR[kernel] / _H_FACTOR["wendland_c2"]  # the same support elsewhere
    layers = 4  # the Wendland kernel's support at h = 2 dx
    c0 = 20.0 * math.sqrt(g * H)
    nu = 0.02 * h * c0 / 8.0
    length = round(5.366 * H / dx) * dx
    m = layers * dx
    world = _world(
        h=h,
        spacing=dx,
        kernel=kernel,
        rest_density=rho0,
        gravity=(0.0, -g),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(-m, -m, length + m, 3.0 * H + m),
        wall_model="adami",
        wall_slip="free-slip",
        solver="delta_sph",
    )
    world.add_boundary(sample_box_walls((-m, -m), (length + 2 * m, 3.0 * H + 2 * m), dx, layers))
    world.add_fluid(sample_lattice((0.0, 0.0), (2.0 * H, H), dx))
    exp = buchner()
    refs = [de_courcy(k + 1) for k in range(len(IMPACT_SENSORS))]
    t_scale = math.sqrt(g / H)
    face = np.linspace(-0.5, 0.5, 5) * IMPACT_FACE * H
    points = np.array([[length, y * H + f] for y in IMPACT_SENSORS for f in face])
    run = _Run(world)
    start = time.perf_counter()
    T, P = [], []
    end = max(IMPACT_WINDOW[1], float(exp[:, 0].max()))
    while world.time * t_scale < end:
        run.until(world.time + 0.01 / t_scale)
        p = world.sample(points, fields="pressure")["pressure"]
        p = np.where(np.isnan(p), 0.0, p) / (rho0 * g * H)  # no fluid near a point: dry
        T.append(world.time * t_scale)
        P.append(p.reshape(len(IMPACT_SENSORS), len(face)).mean(axis=1))
    wall = time.perf_counter() - start
    T_arr, P_arr = np.array(T), np.array(P)
    errors = [trace_error(T_arr, P_arr[:, k], ref) for k, ref in enumerate(refs)]
    noise = [trace_noise(T_arr, P_arr[:, k]) for k in range(len(IMPACT_SENSORS))]
    lo, hi = IMPACT_PLATEAU
    plateau = (T_arr >= lo) & (T_arr <= hi)
    wet = P_arr[:, 0] > 0.3
    return CaseResult(
        case="dam_break_impact",
        label="dam break against a wall, wall pressures",
        resolution=n,
        error=float(np.mean(errors)),
        tolerance=_tolerance(IMPACT_TOL, n),
        metric="mean abs(p - p_ref) over 4 wall sensors, units of rho0 g H",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details={
            "experiment": trace_error(T_arr, P_arr[:, -1], exp),
            "errors": errors,
            "noise": noise,
            "arrival": float(T_arr[np.argmax(wet)]) if wet.any() else math.nan,
            "plateau": float(P_arr[plateau, -1].mean()) if plateau.any() else math.nan,
        },
        series={"T": T_arr, "p": P_arr, "p_exp": exp, "p_ref": refs},
    )


# --------------------------------------------------------------------------- channel flows

POISEUILLE_TOL = {10: 0.025, 20: 0.008, 40: 0.004}
POISEUILLE_TIMES = (0.02, 0.05, 0.1, 0.2, 0.5)


def poiseuille(resolution: int = 20) -> CaseResult:
    """Start-up of plane Poiseuille flow: a periodic channel of width 1 between no-slip walls,
    nu = 1, driven from rest by a body force F = 8 (steady centre speed 1, Re = 1), against the
    series solution of Morris, Fox & Zhu (1997) at t = 0.02, 0.05, 0.1, 0.2 and 0.5.

    Error: max over the times of RMS over rows of (u - u_ref) / u_max. Tolerance: the error
    comes from the wall (the Adami no-slip extrapolation) and the kernel, and converges at about
    second order: measured 1.43 %, 0.36 % and 0.15 % at 10, 20 and 40 rows, held to 2.5, 0.8
    and 0.4 %.
    """
    n = resolution
    nu, force = 1.0, 8.0
    world, dx, _, below, above = _channel(n, nu, 10.0, body_force=(force, 0.0))
    world.add_boundary(below)
    world.add_boundary(above)
    world.add_fluid(_grid(world_xs(world, dx), _rows(0.0, n, dx)))
    return _channel_result(
        world, n, dx, "poiseuille", "Poiseuille start-up", POISEUILLE_TIMES, POISEUILLE_TOL,
        lambda y, t: analytic.poiseuille_startup(y, t, 1.0, force, nu), 1.0,
    )  # fmt: skip


COUETTE_TOL = {10: 0.015, 20: 0.005, 40: 0.002}
COUETTE_TIMES = (0.01, 0.05, 0.1, 0.2, 0.5)


def couette(resolution: int = 20) -> CaseResult:
    """Start-up of plane Couette flow: the upper wall of a periodic channel of width 1 slides
    at speed 1 from t = 0 (it stays in place), nu = 1, against the series solution of Morris,
    Fox & Zhu (1997) at t = 0.01, 0.05, 0.1, 0.2 and 0.5.

    Error: max over the times of RMS over rows of (u - u_ref) / V. Tolerance as Poiseuille's;
    measured 0.85 %, 0.23 % and 0.07 % at 10, 20 and 40 rows, held to 1.5, 0.5 and 0.2 %.
    """
    n = resolution
    nu, speed = 1.0, 1.0
    world, dx, _, below, above = _channel(n, nu, 10.0)
    world.add_boundary(below)
    world.add_boundary(above, velocity=(speed, 0.0))
    world.add_fluid(_grid(world_xs(world, dx), _rows(0.0, n, dx)))
    return _channel_result(
        world, n, dx, "couette", "Couette start-up", COUETTE_TIMES, COUETTE_TOL,
        lambda y, t: analytic.couette_startup(y, t, 1.0, speed, nu), speed,
    )  # fmt: skip


def world_xs(world: SphWorld, dx: float) -> np.ndarray:
    """Particle columns of a periodic channel world."""
    length = world.domain[2]
    return _rows(0.0, round(length / dx), dx)


def _channel_result(world, n, dx, case, label, times, tol, reference, scale) -> CaseResult:
    y = _rows(0.0, n, dx)
    run = _Run(world)
    start = time.perf_counter()
    profiles, errors = [], []
    for t in times:
        run.until(t)
        u = _profile(world, dx, n)
        ref = reference(y, world.time)
        profiles.append((world.time, u, ref))
        errors.append(float(np.sqrt(np.mean((u - ref) ** 2)) / scale))
    wall = time.perf_counter() - start
    return CaseResult(
        case=case,
        label=label,
        resolution=n,
        error=max(errors),
        tolerance=_tolerance(tol, n),
        metric="max over t of RMS (u - u_ref) / u_scale",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details={"error_at": dict(zip([round(t, 4) for t in times], errors, strict=True))},
        series={"y": y, "profiles": profiles},
    )


# --------------------------------------------------------------------------- cavity


def ghia() -> dict[int, dict[str, np.ndarray]]:
    """Ghia, Ghia & Shin (1982): {Re: {"u": (y, u) array, "v": (x, v) array}}."""
    out: dict[int, dict[str, list[tuple[float, float]]]] = {100: {}, 400: {}}
    with (DATA / "ghia1982.csv").open() as f:
        for r in csv.DictReader(line for line in f if not line.startswith("#")):
            for re_ in (100, 400):
                out[re_].setdefault(r["profile"], []).append(
                    (float(r["coordinate"]), float(r[f"re{re_}"]))
                )
    return {k: {p: np.array(v) for p, v in d.items()} for k, d in out.items()}


CAVITY_TOL = {100: {20: 0.09, 30: 0.05, 50: 0.04}, 400: {30: 0.14, 50: 0.10}}
CAVITY_T_END = {100: 20.0, 400: 40.0}


def cavity(reynolds: int = 100, resolution: int = 30) -> CaseResult:
    """Lid-driven square cavity (side 1, lid speed 1 in +x at y = 1, nu = 1/Re), run to
    t = 20 (Re = 100) or 40 (Re = 400), against Ghia, Ghia & Shin (1982): u along x = 0.5 and
    v along y = 0.5, interpolated from the fluid particles (Shepard: SphWorld.sample).

    Error: RMS of (velocity - Ghia) over the interior table points (the corners and the
    misprinted Re = 400 point left out). Tolerance: the lid's corners are singular, WCSPH with
    c0 = 10 has about 1 % of compressibility, and particles disorder in the vortex; measured
    Re = 100: 5.0 % and 2.5 % at 20 and 30 particles per side (held to 9 and 5 %); Re = 400:
    10.2 % and 6.2 % at 30 and 50 (held to 14 and 10 %). (The values move by about 1 % of U
    with round-off changes in the force sum: the vortex's particle disorder is chaotic.)
    """
    if reynolds not in (100, 400):
        raise ValueError(f"reynolds: must be 100 or 400, got {reynolds!r}")
    n = resolution
    dx = 1.0 / n
    h = _h(dx)
    c0, nu = 10.0, 1.0 / reynolds
    m = WALL_LAYERS * dx
    world = _world(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, 0.0),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(-m, -m, 1.0 + m, 1.0 + m),
        wall_model="adami",
        clamp_pressure=False,
    )
    g = _rows(0.0, n, dx)
    k = (np.arange(WALL_LAYERS) + 0.5) * dx
    lid = _grid(np.concatenate([-k[::-1], g, 1.0 + k]), 1.0 + k)
    side_y = np.concatenate([-k[::-1], g])
    fixed = np.vstack([_grid(g, -k), _grid(-k, side_y), _grid(1.0 + k, side_y)])
    world.add_boundary(fixed)
    world.add_boundary(lid, velocity=(1.0, 0.0))
    world.add_fluid(_grid(g, g))
    run = _Run(world)
    start = time.perf_counter()
    run.until(CAVITY_T_END[reynolds])
    wall = time.perf_counter() - start
    ref = ghia()[reynolds]
    u_ref, v_ref = ref["u"], ref["v"]
    pu = np.stack([np.full(len(u_ref), 0.5), u_ref[:, 0]], axis=1)
    pv = np.stack([v_ref[:, 0], np.full(len(v_ref), 0.5)], axis=1)

    def velocity(points: np.ndarray) -> np.ndarray:
        return world.sample(points, "velocity")["velocity"]

    u_sim = velocity(pu)[:, 0]
    v_sim = velocity(pv)[:, 1]
    keep_u = (u_ref[:, 0] > 0) & (u_ref[:, 0] < 1)
    keep_v = (v_ref[:, 0] > 0) & (v_ref[:, 0] < 1)
    if reynolds == 400:
        keep_v &= ~np.isclose(v_ref[:, 0], 0.9063)  # the misprint, see data/ghia1982.csv
    diff = np.concatenate([(u_sim - u_ref[:, 1])[keep_u], (v_sim - v_ref[:, 1])[keep_v]])
    err = float(np.sqrt(np.mean(diff**2)))
    # full centreline profiles for the plot
    line = np.linspace(0.0, 1.0, 101)
    return CaseResult(
        case=f"cavity_re{reynolds}",
        label=f"lid-driven cavity, Re = {reynolds}",
        resolution=n,
        error=err,
        tolerance=_tolerance(CAVITY_TOL[reynolds], n),
        metric="RMS (u, v - Ghia) / U on the centrelines",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details={"t_end": CAVITY_T_END[reynolds]},
        series={
            "u_ref": u_ref,
            "v_ref": v_ref,
            "line": line,
            "u_line": velocity(np.stack([np.full(101, 0.5), line], 1))[:, 0],
            "v_line": velocity(np.stack([line, np.full(101, 0.5)], 1))[:, 1],
        },
    )


# --------------------------------------------------------------------------- Taylor-Green

TAYLOR_GREEN_TOL = {20: 0.3, 40: 0.12, 60: 0.1}


def taylor_green(resolution: int = 40, reynolds: float = 100.0, t_end: float = 1.0) -> CaseResult:
    """Taylor-Green vortex in the unit periodic box, U = 1, nu = 1/Re, from the analytical
    velocity on a lattice, against the kinetic-energy decay exp(-16 pi^2 t / Re).

    This case uses h = 1.5 dx and particle shifting (A = 10, Lind et al. 2012): plain WCSPH
    lines particles up along the stretching directions of the hyperbolic points and loses the
    vortex after t = 0.12 (KE error 80 % at t = 1, measured), a known weakness that transport-
    velocity or shifting schemes fix. The initial pressure is that of a uniform lattice, not
    the vortex's, so acoustic waves of period 1/c0 ride on the decay.

    Error: max over 10 times in [0, t_end] of |KE / KE0 - exp(-16 pi^2 t / Re)| / exp(...).
    Tolerance: measured 21.5 % and 8.2 % at 20 and 40 particles per side (held to 30 and 12 %).
    """
    n = resolution
    dx = 1.0 / n
    h = _h(dx, 1.5)
    c0, nu = 10.0, 1.0 / reynolds
    world = _world(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, 0.0),
        viscosity=nu,
        sound_speed=c0,
        dt=_time_step(h, c0, nu),
        domain=(0.0, 0.0, 1.0, 1.0),
        periodic=(True, True),
        clamp_pressure=False,
        particle_shifting=10.0,
    )
    g = _rows(0.0, n, dx)
    x = _grid(g, g)
    u, v = analytic.taylor_green_velocity(x[:, 0], x[:, 1], 0.0, reynolds)
    world.add_fluid(x, np.stack([u, v], axis=1))
    e0 = world.kinetic_energy()
    run = _Run(world)
    start = time.perf_counter()
    ts, ke = [0.0], [1.0]
    for k in range(1, 11):
        run.until(k * t_end / 10)
        ts.append(world.time)
        ke.append(world.kinetic_energy() / e0)
    wall = time.perf_counter() - start
    ts_a, ke_a = np.array(ts), np.array(ke)
    ref = analytic.taylor_green_energy_ratio(ts_a, reynolds)
    err = float(np.max(np.abs(ke_a - ref) / ref))
    return CaseResult(
        case="taylor_green",
        label=f"Taylor-Green vortex, Re = {reynolds:g}",
        resolution=n,
        error=err,
        tolerance=_tolerance(TAYLOR_GREEN_TOL, n),
        metric="max abs(KE/KE0 - exp(-16 pi^2 t/Re)) / exp(...)",
        n_fluid=world.n_fluid,
        n_boundary=world.n_boundary,
        steps=world.steps,
        max_density_error=run.max_density_error(),
        wall_time=wall,
        details={"ke_ratio_end": float(ke_a[-1]), "ke_ratio_expected": float(ref[-1])},
        series={"t": ts_a, "ke": ke_a, "ke_ref": ref},
    )


# --------------------------------------------------------------------------- registry

#: name -> (function, coarse resolution, fine resolution)
CASES: dict[str, tuple[Any, int, int]] = {
    "hydrostatic": (hydrostatic, 10, 20),
    "hydrostatic_summation": (lambda resolution: hydrostatic(resolution, "summation"), 10, 20),
    "dam_break_square": (lambda resolution: dam_break("square", resolution), 15, 30),
    "dam_break_1x2": (lambda resolution: dam_break("1x2", resolution), 10, 20),
    "dam_break_impact": (dam_break_impact, 40, 80),
    "poiseuille": (poiseuille, 10, 20),
    "couette": (couette, 10, 20),
    "cavity_re100": (lambda resolution: cavity(100, resolution), 20, 30),
    "cavity_re400": (lambda resolution: cavity(400, resolution), 30, 50),
    "taylor_green": (taylor_green, 20, 40),
}


def run_all(fine: bool = False, names: list[str] | None = None) -> list[CaseResult]:
    """Runs the cases (all, or `names`) at their coarse (default) or fine resolution."""
    out = []
    for name in names or list(CASES):
        fn, coarse, fine_res = CASES[name]
        out.append(fn(resolution=fine_res if fine else coarse))
    return out
