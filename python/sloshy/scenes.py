"""Scene builders: functions that return a ready-to-step :class:`sloshy.SphWorld`.

Every builder takes the world's keyword parameters (``h``, ``dt``, ``precision``, ...) as
``**params`` and passes them on; geometry is in the seed's units (the tank's unit cells).
"""

from __future__ import annotations

import bisect
import copy
import math
import numbers
import re
import sys
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ._core import (
    PreflightError,
    PreflightWarning,
    SphWorld,
    sample_box_walls,
    sample_lattice,
    sample_polygon,
    sample_polyline,
)

__all__ = [
    "BUILTIN",
    "PROBE_FIELDS",
    "BUILTIN_ARGS",
    "SceneError",
    "SLOSHING_REFUSALS",
    "TANK_REFUSALS",
    "WAVE_REFUSALS",
    "CHANGE_KEYS",
    "advance",
    "build",
    "dam_break",
    "default_wall_layers",
    "describe_scenes",
    "hydrostatic_tank",
    "load",
    "piston_wave_height",
    "read_toml",
    "resolve",
    "run_options",
    "sample_polygon",
    "sample_polyline",
    "scene_files",
    "sloshing_elevation",
    "sloshing_tank",
    "wave_maker",
]


def default_wall_layers(world: SphWorld) -> int:
    """Layers of wall particles whose thickness covers the kernel support radius."""
    return max(1, math.ceil(world.support_radius / world.spacing - 1e-9))


def _whole(name: str, value: float, spacing: float) -> None:
    n = value / spacing
    if not (math.isfinite(value) and value > 0 and abs(n - round(n)) <= 1e-6 * max(1.0, n)):
        raise ValueError(
            f"{name}: must be a positive multiple of the spacing {spacing}, got {value}"
        )


def _layers(name: str, wall_layers: int | None, world: SphWorld) -> int:
    if wall_layers is None:
        return default_wall_layers(world)
    if (
        isinstance(wall_layers, bool)
        or not isinstance(wall_layers, numbers.Integral)
        or wall_layers < 1
    ):
        raise ValueError(f"{name}: must be an integer >= 1 or None, got {wall_layers!r}")
    return int(wall_layers)


def _tank(
    names: tuple[str, str],
    width: float,
    height: float,
    wall_layers: int | None,
    params: dict[str, Any],
):
    for name, value in zip(names, (width, height), strict=True):
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a positive number, got {value!r}")
    params.setdefault("domain", (0.0, 0.0, width, height))
    world = SphWorld(**params)
    dx = world.spacing
    _whole(names[0], width, dx)
    _whole(names[1], height, dx)
    layers = _layers("wall_layers", wall_layers, world)
    if 2 * layers * dx >= min(width, height):
        raise ValueError(
            f"wall_layers: {layers} layers of {dx} leave no room inside a {width} x {height} tank"
        )
    return world, dx, layers


def dam_break(
    res_x: float = 48,
    res_y: float = 32,
    fluid_width: float = 16,
    fluid_height: float = 16,
    wall_layers: int | None = None,
    **params: Any,
) -> SphWorld:
    """The seed's dam break: a res_x x res_y tank of unit cells with fixed
    particles along floor, roof and both walls, and a fluid_width x fluid_height block of fluid
    in the lower-left corner, moved up and right past the wall.

    Particles sit on the lattice of spacing dx (``spacing``, default h = 0.5: the seed's 2 x 2
    particles per unit cell at offsets 0.25 and 0.75). ``wall_layers`` layers of wall particles
    line the inside of the tank: 1 is the seed's single layer; the default (None) is enough
    layers to cover the kernel support radius (2 with the seed's h and dx). The domain defaults
    to the tank, so a particle leaking through a wall raises DivergenceError. The sound speed
    defaults to the seed's, ``sound_speed="seed"`` (|g| / eta = 980 at the seed's g and eta),
    as do all the other parameters: this is the seed's scene. ``sound_speed=None`` derives it
    from the scene instead (10 x the column's free-fall speed: 125 for the default column).
    """
    params.setdefault("sound_speed", "seed")
    world, dx, layers = _tank(("res_x", "res_y"), res_x, res_y, wall_layers, params)
    _whole("fluid_width", fluid_width, dx)
    _whole("fluid_height", fluid_height, dx)
    inner_w, inner_h = res_x - 2 * layers * dx, res_y - 2 * layers * dx
    if fluid_width > inner_w + 1e-9 or fluid_height > inner_h + 1e-9:
        raise ValueError(
            f"fluid_width, fluid_height: a {fluid_width} x {fluid_height} block does not fit "
            f"inside the walls ({inner_w} x {inner_h})"
        )
    offset = layers * dx
    world.add_boundary(sample_box_walls((0.0, 0.0), (res_x, res_y), dx, layers))
    world.add_fluid(sample_lattice((offset, offset), (fluid_width, fluid_height), dx))
    return world


def hydrostatic_tank(
    width: float,
    height: float,
    fluid_height: float,
    wall_layers: int | None = None,
    start: str = "hydrostatic",
    motion: dict[str, Any] | None = None,
    **params: Any,
) -> SphWorld:
    """A width x height tank (walls as in :func:`dam_break`) filled wall to wall with fluid at
    rest: fluid_height / spacing rows of it above the floor's inner face. At equilibrium the
    pressure is rho0 |g| (H - y), H being the free surface.

    The scene's defaults choose what a tank at rest needs: ``solver="delta_sph"`` and
    ``wall_model="adami"`` unless given. The combinations in :data:`TANK_REFUSALS`, measured
    not to hold the hydrostatic pressure, are refused before the first step with a
    PreflightWarning (PreflightError under ``preflight="error"``) that names the reason and a
    setting that works.

    The sound speed, unless given, is derived as for any world from the fluid at rest:
    10 sqrt(2 |g| fluid_height), Mach 0.1 for the fastest free fall the column could make
    (see :class:`SphWorld`); the scene passes it on explicitly, so that the compressed start
    below and the world share one stiffness (``sound_speed_source`` then says "given").

    ``start="hydrostatic"`` (the default) starts the fluid in that equilibrium: each row is
    compressed to the density the equation of state gives its depth, rho0 (1 + rho0 |g| d /
    k)^(1 / gamma) (k the stiffness), by spacing the rows dx rho0 / rho apart (the summation
    density then sums to it) and, where density is state (delta-SPH), by starting the
    densities at it; H is then slightly below the floor + fluid_height of an uncompressed
    column. Without it (``start="lattice"``, or under a gravity ramp or a gravity that is not
    along -y, where no such state exists) the fluid starts on the uncompressed lattice and
    falls into its equilibrium, ringing with pressure waves that nothing in a tank at rest
    damps quickly.

    ``motion``, a motion law (see :meth:`SphWorld.add_boundary`), moves the whole tank by it
    (a shaken tank: :func:`sloshing_tank`); the domain then defaults to None (unbounded).
    """
    if start not in ("hydrostatic", "lattice"):
        raise ValueError(f'start: must be "hydrostatic" or "lattice", got {start!r}')
    params.setdefault("solver", "delta_sph")
    params.setdefault("wall_model", "adami")
    if motion is not None:
        params.setdefault("domain", None)
    world, dx, layers = _tank(("width", "height"), width, height, wall_layers, params)
    offset = layers * dx
    _whole("fluid_height", fluid_height, dx)
    inner_w, inner_h = width - 2 * offset, height - 2 * offset
    if fluid_height > inner_h + 1e-9:
        raise ValueError(
            f"fluid_height: {fluid_height} does not fit inside the walls (inner height {inner_h})"
        )
    fluid = sample_lattice((offset, offset), (inner_w, fluid_height), dx)
    if params.get("sound_speed") is None:
        world, dx, layers = _tank(
            ("width", "height"), width, height, wall_layers, _with_sound_speed(params, fluid)
        )
    world.add_boundary(sample_box_walls((0.0, 0.0), (width, height), dx, layers), motion=motion)
    _refuse_for_tank(world)
    _add_at_rest(world, fluid, offset, start)
    return world


def _with_sound_speed(params: dict[str, Any], fluid: np.ndarray) -> dict[str, Any]:
    """`params` with the sound speed a world derives from `fluid` on its lattice, before the
    rows are compressed (which would shorten the column it derives from): the compressed
    start and the world then share one stiffness."""
    probe = SphWorld(**params)
    probe.add_fluid(fluid)
    params["sound_speed"] = probe.sound_speed
    return params


def _add_at_rest(world: SphWorld, fluid: np.ndarray, floor: float, start: str) -> None:
    """Adds the lattice block `fluid`, whose rows stand on the floor's face at y = `floor`:
    with ``start="hydrostatic"`` (and a gravity along -y without a ramp) each row compressed
    to the Tait density of its depth (see :func:`hydrostatic_tank`), else as it is."""
    gx, gy = world.gravity
    if start == "lattice" or world.ramp_time > 0.0 or gx != 0.0 or gy >= 0.0:
        world.add_fluid(fluid)
        return
    dx = world.spacing
    row = np.rint((fluid[:, 1] - floor) / dx - 0.5).astype(int)
    ratio = _hydrostatic_compression(int(row.max()) + 1, dx, -gy, world.rest_density,
                                     world.stiffness, world.gamma)  # fmt: skip
    # rows from the floor up, each dx / ratio thick
    thickness = dx / ratio
    centres = floor + np.cumsum(thickness) - 0.5 * thickness
    fluid = fluid.copy()
    fluid[:, 1] = centres[row]
    world.add_fluid(fluid)
    state = world.solver_state()
    if "densities" in state:
        world.set_solver_state({"densities": state["densities"] * ratio[row]})


def sloshing_tank(
    width: float = 1.0,
    height: float = 0.8,
    fluid_height: float = 0.5,
    amplitude: float = 0.01,
    period: float = 1.5,
    wall_layers: int | None = None,
    **params: Any,
) -> SphWorld:
    """A tank shaken sideways: a tank whose inside is width x height (its walls around it,
    their outer corner at the origin, so the inside starts at x = y = wall_layers x spacing),
    filled fluid_height deep from the hydrostatic start of :func:`hydrostatic_tank` (the
    same refusals), whose walls follow the motion law x(t) = amplitude (cos(2 pi t / period)
    - 1), starting at rest. Unless given: delta-SPH, Adami walls, the quintic spline, spacing
    0.02, an adaptive time step and water's viscosity, 1e-6 m^2/s (the default 0.08 damps the
    sloshing within a second: measured, a wall elevation of 6 mm against theory's 41).

    Linear potential theory gives the sloshing it excites (Faltinsen & Timokha 2009,
    "Sloshing", ch. 5): the first mode's period is 2 pi / sqrt(g k tanh(k h)), k = pi / width
    (1.18 s for the defaults, against the forcing's 1.5 s), and :func:`sloshing_elevation`
    the elevation at the left wall. The options measured not to follow it (the first mode
    more than 10 % RMS off over 6 s, tests/test_wave_scenes.py) are refused before the first
    step, as :data:`SLOSHING_REFUSALS` says.
    """
    if not (isinstance(amplitude, numbers.Real) and math.isfinite(amplitude)):
        raise ValueError(f"amplitude: must be a finite number, got {amplitude!r}")
    if not (isinstance(period, numbers.Real) and math.isfinite(period) and period > 0):
        raise ValueError(f"period: must be a positive number, got {period!r}")
    for name, value in (("width", width), ("height", height)):
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a positive number, got {value!r}")
    params.setdefault("spacing", 0.02)
    params.setdefault("time_step", "adaptive")
    params.setdefault("viscosity", 1e-6)
    params.setdefault("kernel", "quintic_spline")
    probe = SphWorld(**(params | {"domain": None}))
    wall = _layers("wall_layers", wall_layers, probe) * probe.spacing
    outer = (width + 2 * wall, height + 2 * wall)
    reach = 2.0 * abs(amplitude)  # x(t) spans [-2 amplitude, 0]
    lo = -reach if amplitude > 0 else 0.0
    params.setdefault("domain", (lo, 0.0, lo + outer[0] + reach, outer[1]))
    law = {"sine": {"amplitude": (amplitude, 0.0), "period": period, "phase": math.pi / 2}}
    world = hydrostatic_tank(*outer, fluid_height, wall_layers, motion=law, **params)
    _refuse(world, SLOSHING_REFUSALS, "sloshing")
    return world


def sloshing_elevation(
    t: np.ndarray,
    width: float,
    depth: float,
    amplitude: float,
    period: float,
    g: float = 9.8,
    modes: int = 50,
) -> np.ndarray:
    """Linear potential theory's free-surface elevation at the left wall of a rectangular tank
    (width, fluid depth) moved sideways by x(t) = amplitude (cos(w t) - 1), w = 2 pi / period,
    from rest: the sum over the antisymmetric modes n = 1, 3, ... (k_n = n pi / width,
    w_n^2 = g k_n tanh(k_n depth)) of beta_n'' + w_n^2 beta_n = (w_n^2 / g) (4 width /
    (n pi)^2) x'', whose solution from rest is beta_n = F_n (cos(w t) - cos(w_n t)) /
    (w_n^2 - w^2) with F_n = -(w_n^2 / g) (4 width / (n pi)^2) amplitude w^2 (derived as in
    Faltinsen & Timokha 2009, ch. 5, for a forced rectangular tank; the right wall's elevation
    is its negative)."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * math.pi / period
    out = np.zeros_like(t)
    for n in range(1, 2 * modes, 2):
        k = n * math.pi / width
        wn2 = g * k * math.tanh(k * depth)
        f = -(wn2 / g) * (4.0 * width / (n * math.pi) ** 2) * amplitude * w * w
        out += f * (np.cos(w * t) - np.cos(math.sqrt(wn2) * t)) / (wn2 - w * w)
    return out


def wave_maker(
    length: float = 6.0,
    depth: float = 0.5,
    height: float = 1.0,
    stroke: float = 0.05,
    period: float = 1.2,
    wall_layers: int | None = None,
    start: str = "hydrostatic",
    **params: Any,
) -> SphWorld:
    """A piston wave maker: a flume `length` long filled `depth` deep, a vertical piston at
    its upstream end (x = 0) moving x(t) = (stroke / 2) (1 - cos(2 pi t / period)) from rest,
    and a vertical wall at its far end, which reflects the waves (they are back at the
    middle of the default flume after 8.2 s, at the group velocity of 1.10 m/s). The fluid
    starts at rest as in
    :func:`hydrostatic_tank` (with its refusals). Unless given: delta-SPH, Adami walls, the
    quintic spline, spacing 0.02, an adaptive time step and water's viscosity, 1e-6 m^2/s.

    Linear wave-maker theory (Biesel & Suquet 1951; Dean & Dalrymple 1991, sec. 6.3) gives the
    height of the progressive waves away from the piston: H / stroke = 2 (cosh 2kh - 1) /
    (sinh 2kh + 2kh), k from w^2 = g k tanh(k h) (:func:`piston_wave_height`: 7.1 cm for the
    defaults). The options measured not to make it (more than 10 % off at a gauge 1, 2 or 3 m
    from the piston, tests/test_wave_scenes.py) are refused before the first step, as
    :data:`WAVE_REFUSALS` says.
    """
    for name, value in (("length", length), ("depth", depth), ("period", period)):
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a positive number, got {value!r}")
    if not (isinstance(stroke, numbers.Real) and math.isfinite(stroke) and stroke >= 0):
        raise ValueError(f"stroke: must be a number >= 0, got {stroke!r}")
    if start not in ("hydrostatic", "lattice"):
        raise ValueError(f'start: must be "hydrostatic" or "lattice", got {start!r}')
    params.setdefault("spacing", 0.02)
    params.setdefault("time_step", "adaptive")
    params.setdefault("viscosity", 1e-6)
    params.setdefault("kernel", "quintic_spline")
    params.setdefault("solver", "delta_sph")
    params.setdefault("wall_model", "adami")
    world = SphWorld(**params)
    dx = world.spacing
    for name, value in (("length", length), ("depth", depth), ("height", height)):
        _whole(name, value, dx)
    if not depth < height:
        raise ValueError(f"height: must be above the depth {depth}, got {height!r}")
    layers = _layers("wall_layers", wall_layers, world)
    wall = layers * dx
    params.setdefault("domain", (-wall, -wall, length + wall, height))
    fluid = sample_lattice((0.0, 0.0), (length, depth), dx)
    if params.get("sound_speed") is None:
        _with_sound_speed(params, fluid)
    world = SphWorld(**params)
    # the floor (under the piston too), the far wall, then the piston: layers to the left of
    # each polyline's direction of travel
    world.add_boundary(sample_polyline([(length + wall, 0.0), (-wall, 0.0)], dx, layers))
    world.add_boundary(sample_polyline([(length, height), (length, 0.0)], dx, layers))
    law = {"sine": {"amplitude": (stroke / 2, 0.0), "period": period, "phase": -math.pi / 2}}
    world.add_boundary(sample_polyline([(0.0, 0.0), (0.0, height)], dx, layers), motion=law)
    _refuse_for_tank(world)
    _refuse(world, WAVE_REFUSALS, "waves")
    _add_at_rest(world, fluid, 0.0, start)
    return world


def piston_wave_height(stroke: float, period: float, depth: float, g: float = 9.8) -> float:
    """The height of the waves a piston of this stroke and period makes in water this deep,
    by linear wave-maker theory (Biesel & Suquet 1951; Dean & Dalrymple 1991, eq. 6.23):
    H = stroke 2 (cosh 2kh - 1) / (sinh 2kh + 2kh), k the root of w^2 = g k tanh(k h)."""
    w2 = (2.0 * math.pi / period) ** 2
    k = w2 / g  # deep-water guess, then Newton on f(k) = g k tanh(k h) - w^2
    for _ in range(50):
        th = math.tanh(k * depth)
        f = g * k * th - w2
        k -= f / (g * th + g * k * depth * (1.0 - th * th))
    kh2 = 2.0 * k * depth
    return stroke * 2.0 * (math.cosh(kh2) - 1.0) / (math.sinh(kh2) + kh2)


#: What does not hold a tank at rest, measured in the built-in "hydrostatic" scene (24 x 16,
#: 8 deep, h = dx = 0.5, dt = 5e-4, hydrostatic start, the sound speed derived from the scene:
#: c0 = 10 sqrt(2 g 8) = 125) over 20 s against what a tank at rest has to give: pressure
#: within 2 % RMS of rho0 g (H - y) below the top two rows, floor pressure within 3 %, kinetic
#: energy below 1e-4 m g H per particle and not growing (tests/test_scene_options.py).
#: (solver, wall model or None for any, kernel or None for any) -> the reason, with a setting
#: that works. (The Wendland C2 kernel at the scene's h = dx, 3.4 to 3.9 % RMS off with
#: delta-SPH at c0 = 125 and 980, is refused in every scene by the pre-flight check
#: kernel_resolution: it sums a lattice 3.8 % off below h = 1.5 dx.)
TANK_REFUSALS: dict[tuple[str, str | None, str | None], str] = {
    ("wcsph", "summation", None): (
        "wcsph's summation density with summation walls scatters particle pressures: measured "
        "at c0 = 125 after 20 s, 2.2 to 9.4 % RMS off rho0 g (H - y) and the floor 2.9 to 21 % "
        'off; use solver="delta_sph" (the scene\'s default), or wall_model="adami" with '
        'kernel="quintic_spline" (1.0 % RMS)'
    ),
    **{
        ("wcsph", "adami", kernel): (
            f"wcsph's summation density with Adami walls and the {name} scatters particle "
            f"pressures: measured at c0 = 125 after 20 s, {rms} % RMS off rho0 g (H - y) and "
            f'the floor {floor} % off; use solver="delta_sph" (the scene\'s default), or '
            'kernel="quintic_spline" (1.0 % RMS)'
        )
        for kernel, name, rms, floor in (
            ("cubic_spline", "cubic spline", 3.3, 2.3),
            ("wendland_c2", "Wendland C2 kernel", 4.2, 6.5),
        )
    },
    ("dfsph", None, None): (
        "dfsph's pressure is only what keeps each step's density from compressing, not the "
        "hydrostatic field: measured after 20 s, 4.6 to 14 % RMS off rho0 g (H - y), the "
        "floor row 0.6 to 9 % off, and the kinetic energy (falling) still 2e-4 to 2e-3 m g H "
        "per particle over the second half; use "
        'solver="delta_sph" (the scene\'s default)'
    ),
}


#: What does not follow linear sloshing theory in the built-in "sloshing" scene (its
#: defaults otherwise: 1 m x 0.5 m of water, dx = 0.02, shaken 1 cm at 1.5 s), beyond what
#: TANK_REFUSALS already refuses: the first mode more than 10 % RMS off the modal solution
#: over 6 s (tests/test_wave_scenes.py). Measured: delta-SPH with the quintic spline 2.2 % (Adami
#: walls) and 2.3 % (summation walls), with the Wendland C2 kernel 4.2 and 4.8 %.
SLOSHING_REFUSALS: dict[tuple[str, str | None, str | None], str] = {
    ("delta_sph", None, "cubic_spline"): (
        "the cubic spline (h = 1.3 dx) damps the sloshing: measured, the first mode 18 to 19 % "
        "RMS off linear theory over 6 s, its free oscillation fading within seconds; use "
        'kernel="quintic_spline" (the scene\'s default: 2.2 %) or "wendland_c2" (4.2 to 4.8 %)'
    ),
    ("wcsph", "adami", "quintic_spline"): (
        "wcsph damps the sloshing more than delta-SPH: measured, the first mode 10.8 % RMS off "
        'linear theory over 6 s; use solver="delta_sph" (the scene\'s default: 2.2 %)'
    ),
}

#: What does not make the waves of linear wave-maker theory in the built-in "wave-maker"
#: scene (a 6 m flume 0.5 m deep, dx = 0.02, stroke 5 cm at 1.2 s), beyond TANK_REFUSALS: the
#: first-harmonic wave height more than 10 % off Biesel's at a gauge 1, 2 or 3 m from the
#: piston (tests/test_wave_scenes.py). Measured (x = 1, 2, 3 m): delta-SPH with the quintic
#: spline -5.3, +0.7, +1.3 % (Adami walls) and -7.2, -0.8, +1.2 % (summation walls), with the
#: Wendland C2 kernel -7.5, -4.5, -5.7 % and -8.0, -4.1, -5.9 %.
WAVE_REFUSALS: dict[tuple[str, str | None, str | None], str] = {
    ("delta_sph", None, "cubic_spline"): (
        "the cubic spline (h = 1.3 dx) damps the waves as they travel: measured, their height "
        "11 to 14 % below Biesel's 1 m from the piston, 17 to 21 % at 2 m and 24 to 31 % at "
        '3 m; use kernel="quintic_spline" (the scene\'s default) or "wendland_c2"'
    ),
    ("wcsph", "adami", "quintic_spline"): (
        "wcsph damps the waves more than delta-SPH: measured, their height 10, 12 and 17 % "
        "below Biesel's 1, 2 and 3 m from the piston; use solver=\"delta_sph\" (the scene's "
        "default)"
    ),
}


def _refuse_for_tank(world: SphWorld) -> None:
    """Warns (raises under preflight="error") for a combination in TANK_REFUSALS."""
    _refuse(world, TANK_REFUSALS, "tank_at_rest")


def _refuse(
    world: SphWorld, refusals: dict[tuple[str, str | None, str | None], str], code: str
) -> None:
    """Warns (raises under preflight="error") for the world's (solver, wall model, kernel) in
    `refusals` (None: any), as a pre-flight finding `code`."""
    mode = world.parameters()["preflight"]
    if mode == "off":
        return
    for (solver, wall, kernel), why in refusals.items():
        if (
            world.solver == solver
            and wall in (None, world.wall_model)
            and kernel
            in (
                None,
                world.kernel,
            )
        ):
            if mode == "error":
                err = PreflightError(
                    f"pre-flight checks failed (nothing was stepped):\n{code}: {why}"
                )
                err.findings = [(code, why)]
                raise err
            warnings.warn(PreflightWarning(f"{code}: {why}"), stacklevel=_caller_level())


def _caller_level() -> int:
    """The stacklevel of a warning issued by this module's caller of `_caller_level` that
    points at the first frame outside the sloshy package (the user's call of a builder,
    however deep the builders call one another)."""
    package = str(Path(__file__).parent)
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


def _hydrostatic_compression(
    rows: int, dx: float, g: float, rho0: float, stiffness: float, gamma: float
) -> np.ndarray:
    """rho / rho0 of each of `rows` rows of thickness dx rho0 / rho (bottom first) in a column
    under gravity g, at the Tait density of the pressure rho0 g (depth of the row's centre):
    the depths depend on the compression above, so it is iterated to a fixed point (the
    compression is below 1 % at c0 >= 10 sqrt(g H); three rounds reach round-off)."""
    ratio = np.ones(rows)
    for _ in range(6):
        thickness = dx / ratio
        above = np.cumsum(thickness[::-1])[::-1] - 0.5 * thickness  # depth of each centre
        ratio = (1.0 + rho0 * g * above / stiffness) ** (1.0 / gamma)
    return ratio


# --------------------------------------------------------------------------- scene files


class SceneError(ValueError):
    """A scene description was rejected; the message names the key and, for files, the line."""


SECTIONS = {
    "world": "SphWorld keyword arguments",
    "run": "defaults of `sloshy run`: until or steps, every or frame_time, format",
    "fluid": "fluid: a block (lower, size), a polygon (points) or a file (file); velocity",
    "box": "tank walls lining a box: lower, size, layers, velocity or motion, moving",
    "wall": "walls along a polyline: points, layers, velocity or motion, moving",
    "polygon": "solid obstacles: points, layers (omit to fill), velocity or motion, moving",
    "emitter": "open inflow: a line (start, end) emitting rows at velocity; spacing",
    "outlet": "open outflow: a box (lower, upper) whose fluid is removed each step",
    "probe": "field probes (probes.csv of `sloshy run`): points or line, name, fields",
    "change": "parameters set during a run: time, and gravity, body_force or viscosity",
}
_KEYS = {
    "run": {"until", "steps", "every", "frame_time", "format"},
    "fluid": {"lower", "size", "points", "file", "velocity"},
    "box": {"lower", "size", "layers", "velocity", "moving", "motion"},
    "wall": {"points", "layers", "velocity", "moving", "motion"},
    "polygon": {"points", "layers", "velocity", "moving", "motion"},
    "emitter": {"start", "end", "velocity", "spacing"},
    "outlet": {"lower", "upper"},
    "probe": {"points", "line", "name", "fields"},
    "change": {"time", *("gravity", "body_force", "viscosity")},
}
_LINE_KEYS = {"start", "end", "n"}
#: The fields a probe samples (SphWorld.sample's names), in the order of probes.csv's columns.
PROBE_FIELDS = ("pressure", "velocity", "density")
#: The forms of a [[fluid]] entry: the keys each needs.
_FLUID_FORMS = {"block": {"lower", "size"}, "polygon": {"points"}, "file": {"file"}}
_REQUIRED = {
    "fluid": set(),
    "box": {"lower", "size"},
    "wall": {"points"},
    "polygon": {"points"},
    "emitter": {"start", "end", "velocity"},
    "outlet": {"lower", "upper"},
}


class _Locator:
    """Finds the line of a key in TOML text (for error messages): `where(section, index, key)`
    is "file:line: " for the line that writes section[index].key, however it is written (under
    a [section] or [[section]] header, as a dotted or quoted key, in an inline table or an
    array of them); the line of the nearest enclosing table or entry if the key is not there,
    "file: " if the section is not."""

    def __init__(self, text: str | None, name: str):
        self.lines = _key_lines(text) if text is not None else None
        self.name = name

    def where(self, section: str, index: int | None, key: str | None) -> str:
        if self.lines is None:
            return ""
        if index is not None and (section, index) not in self.lines:
            index = None  # [section] is a single table, read as its only entry
        path = [section, *([] if index is None else [index]), *([] if key is None else [key])]
        while path and tuple(path) not in self.lines:
            path.pop()
        return f"{self.name}:{self.lines[tuple(path)]}: " if path else f"{self.name}: "


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key_lines(text: str) -> dict[tuple[str | int, ...], int]:
    """Every key path of TOML document `text` (keys, and indices of array entries, as tomllib
    nests them) and the line (1-based) where it is first written: a table's header, a key's
    first (dotted) part, an array entry's first character. Only positions are read; the values
    are tomllib's. Text it cannot follow (not TOML) yields the paths found before that point."""
    scan = _TomlScan(text)
    try:
        scan.document()
    except (IndexError, ValueError):  # the end of the text, or what TOML does not allow
        pass  # tomllib reports the error itself; the lines found so far are right
    return scan.found


class _TomlScan:
    """The position scanner behind :func:`_key_lines` (TOML 1.0, as tomllib reads it)."""

    def __init__(self, text: str):
        self.s, self.i = text, 0
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self.found: dict[tuple[str | int, ...], int] = {}

    def record(self, path: tuple[str | int, ...], at: int) -> None:
        self.found.setdefault(path, bisect.bisect_right(self.starts, at))

    def skip(self, newlines: bool = False) -> None:
        """Past blanks (and newlines and comments, where `newlines`)."""
        while self.i < len(self.s):
            c = self.s[self.i]
            if c in " \t" or (newlines and c in "\r\n"):
                self.i += 1
            elif newlines and c == "#":
                while self.i < len(self.s) and self.s[self.i] != "\n":
                    self.i += 1
            else:
                return

    def expect(self, token: str) -> None:
        if not self.s.startswith(token, self.i):
            raise ValueError(f"expected {token!r} at offset {self.i}")
        self.i += len(token)

    def document(self) -> None:
        table: tuple[str | int, ...] = ()
        arrays: dict[tuple[str | int, ...], int] = {}  # [[array]] path -> entries so far
        while True:
            self.skip(newlines=True)
            if self.i >= len(self.s):
                return
            at = self.i
            if self.s.startswith("[[", at):
                self.i += 2
                *parent, last = self.key()
                self.expect("]]")
                path = (*self.resolve(parent, arrays, at), last)
                self.record(path, at)
                arrays[path] = arrays.get(path, 0) + 1
                table = (*path, arrays[path] - 1)
                self.record(table, at)
            elif self.s[at] == "[":
                self.i += 1
                table = self.resolve(self.key(), arrays, at)
                self.expect("]")
            else:
                self.pair(table)

    def resolve(self, keys, arrays, at: int) -> tuple[str | int, ...]:
        """The path of header keys `keys`: through the last entry of each [[array]] on the
        way (`[fluid.extra]` after `[[fluid]]` is in fluid's last entry)."""
        path: tuple[str | int, ...] = ()
        for k in keys:
            path = (*path, k)
            if path in arrays:
                path = (*path, arrays[path] - 1)
            self.record(path, at)
        return path

    def pair(self, table: tuple[str | int, ...]) -> None:
        """A `dotted.key = value` in `table`."""
        at = self.i
        keys = self.key()
        for n in range(1, len(keys) + 1):
            self.record((*table, *keys[:n]), at)
        self.expect("=")
        self.skip()
        self.value((*table, *keys))

    def key(self) -> list[str]:
        """The parts of a (dotted) key: bare, "basic" (decoded by tomllib) or 'literal'."""
        parts = []
        while True:
            self.skip()
            at = self.i
            if self.s[at] == '"':
                self.i = self.string_end(at)
                parts.append(tomllib.loads(f"k = {self.s[at : self.i]}")["k"])
            elif self.s[at] == "'":
                self.i = self.s.index("'", at + 1) + 1
                parts.append(self.s[at + 1 : self.i - 1])
            else:
                m = _BARE_KEY.match(self.s, at)
                if m is None:
                    raise ValueError(f"no key at offset {at}")
                parts.append(m.group())
                self.i = m.end()
            self.skip()
            if not self.s.startswith(".", self.i):
                return parts
            self.i += 1

    def string_end(self, at: int) -> int:
        """The offset just past the string that starts at `at`."""
        s = self.s
        quote = s[at]
        if s.startswith(quote * 3, at):  # multi-line: up to two more quotes belong to it
            j = at + 3
            while not s.startswith(quote * 3, j):
                if j >= len(s):
                    raise ValueError(f"unterminated string at offset {at}")
                j += 2 if quote == '"' and s[j] == "\\" else 1
            j += 3
            for _ in range(2):
                if j < len(s) and s[j] == quote:
                    j += 1
            return j
        j = at + 1
        while s[j] != quote:
            j += 2 if quote == '"' and s[j] == "\\" else 1
        return j + 1

    def value(self, path: tuple[str | int, ...]) -> None:
        s, at = self.s, self.i
        if s[at] in "\"'":
            self.i = self.string_end(at)
        elif s[at] == "[":  # an array: entry n at path + (n,)
            self.i += 1
            n = 0
            while True:
                self.skip(newlines=True)
                if s[self.i] == "]":
                    break
                self.record((*path, n), self.i)
                self.value((*path, n))
                n += 1
                self.skip(newlines=True)
                if s[self.i] == ",":
                    self.i += 1
            self.i += 1
        elif s[at] == "{":  # an inline table
            self.i += 1
            while True:
                self.skip(newlines=True)
                if s[self.i] == "}":
                    break
                self.pair(path)
                self.skip(newlines=True)
                if s[self.i] == ",":
                    self.i += 1
            self.i += 1
        else:  # a number, boolean or date (which may hold a space): up to what ends a value
            while self.i < len(s) and s[self.i] not in ",]}#\r\n":
                self.i += 1
            if self.i == at:
                raise ValueError(f"no value at offset {at}")


def _pair(value: Any, what: str) -> tuple[float, float]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise TypeError(f"must be two numbers, got {value!r}")
    return float(value[0]), float(value[1])


def _points(value: Any, minimum: int) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) < minimum:
        raise TypeError(f"must be a list of at least {minimum} [x, y] points")
    return np.array([_pair(p, "point") for p in value])


def _layers_of(entry: dict, world: SphWorld, required: bool = True) -> int | None:
    layers = entry.get("layers")
    if layers is None:
        return default_wall_layers(world) if required else None
    if isinstance(layers, bool) or not isinstance(layers, int) or layers < 1:
        raise TypeError(f"must be an integer >= 1, got {layers!r}")
    return layers


def _world_keys() -> set[str]:
    """The keyword arguments SphWorld(...) takes."""
    return set(SphWorld().parameters()) | {"threads"}


def build(
    spec: dict[str, Any],
    source: str | None = None,
    name: str = "<scene>",
    base: str | Path | None = None,
):
    """A world from a scene description (the same names as a scene file's sections), and the
    run options of its [run] section. `source` (the TOML text) lets errors name lines; a
    ``[[fluid]] file`` is read relative to `base` (default: the folder of the file `name`,
    if it is one, else the working directory). A scene
    with [[probe]] entries also returns them in the run options, as ``run["probes"]``: a list
    of {"name", "points" (a list of [x, y]), "fields"} that `sloshy run` samples every frame;
    one with [[change]] entries returns them as ``run["changes"]`` (see :func:`advance`).

        world, run = sloshy.scenes.build({
            "world": {"h": 0.5, "domain": [0, 0, 20, 12]},
            "box": [{"lower": [0, 0], "size": [20, 12]}],
            "fluid": [{"lower": [1, 1], "size": [6, 6]}],
        })
    """
    where = _Locator(source, name)
    if base is None:
        base = Path(name).parent if Path(name).is_file() else Path.cwd()
    base = Path(base)
    if not isinstance(spec, dict):
        raise SceneError(f"{name}: a scene is a table of sections, got {type(spec).__name__}")
    for section in spec:
        if section not in SECTIONS:
            raise SceneError(
                f"{where.where(section, None, None)}unknown section [{section}]; "
                f"known: {', '.join(SECTIONS)}"
            )
    if not isinstance(spec.get("world", {}), dict):
        raise SceneError(f"{where.where('world', None, None)}[world] must be a table of arguments")
    params = dict(spec.get("world", {}))
    known = _world_keys()
    for key in params:
        if key not in known:
            raise SceneError(
                f"{where.where('world', None, key)}world.{key}: unknown key; "
                f"known: {', '.join(sorted(known))}"
            )
    try:
        world = SphWorld(**params)
    except (TypeError, ValueError) as e:
        key = str(e).split(":")[0]
        raise SceneError(
            f"{where.where('world', None, key if key in params else None)}world.{e}"
        ) from None
    run = run_options(spec.get("run", {}), where, world.time_step)
    dx = world.spacing
    for section in ("box", "wall", "polygon", "fluid", "emitter", "outlet"):
        entries = spec.get(section, [])
        if isinstance(entries, dict):
            entries = [entries]
        if not isinstance(entries, list):
            raise SceneError(
                f"{where.where(section, None, None)}{section}: must be tables ([[{section}]])"
            )
        for i, entry in enumerate(entries):
            label = f"{section}[{i}]"
            if not isinstance(entry, dict):
                raise SceneError(
                    f"{where.where(section, None, None)}{label}: must be a table ([[{section}]])"
                )
            for key in entry:
                if key not in _KEYS[section]:
                    raise SceneError(
                        f"{where.where(section, i, key)}{label}.{key}: unknown key; "
                        f"known: {', '.join(sorted(_KEYS[section]))}"
                    )
            missing = _REQUIRED[section] - set(entry)
            if missing:
                raise SceneError(
                    f"{where.where(section, i, None)}{label}: missing {', '.join(sorted(missing))}"
                )
            key = None
            try:
                key = "velocity"
                velocity = _pair(entry.get("velocity", (0.0, 0.0)), key)
                if section in ("emitter", "outlet"):  # a line or a box: two points
                    ends = []
                    for key in ("start", "end") if section == "emitter" else ("lower", "upper"):
                        ends.append(_pair(entry[key], key))
                    key = None  # the world's errors name their argument
                    if section == "emitter":
                        world.add_emitter(*ends, velocity, entry.get("spacing"))
                    else:
                        world.add_outlet(*ends)
                    continue
                if section == "fluid":
                    form = _fluid_form(entry)
                    if form == "file":
                        key = "file"
                        pts, vel = _fluid_file(entry, base, velocity)
                    else:
                        if form == "polygon":
                            key = "points"
                            poly = _points(entry["points"], 3)
                            key = None  # the sampler's errors name their argument
                            pts = sample_polygon(poly, dx)
                        else:
                            key = "lower"
                            lower = _pair(entry["lower"], key)
                            key = "size"
                            size = _pair(entry["size"], key)
                            pts = sample_lattice(lower, size, dx)
                        vel = np.tile(velocity, (len(pts), 1))
                    key = None
                    world.add_fluid(pts, vel)
                    continue
                key = "motion"
                motion = _motion(entry, base) if "motion" in entry else None
                key = "moving"
                moving = entry.get("moving", motion is not None)
                if not isinstance(moving, bool):
                    raise TypeError(f"must be true or false, got {moving!r}")
                key = "layers"
                layers = _layers_of(entry, world, required=section != "polygon")
                if section == "box":
                    key = "lower"
                    lower = _pair(entry["lower"], key)
                    key = "size"
                    size = _pair(entry["size"], key)
                    pts = sample_box_walls(lower, size, dx, layers)
                else:
                    key = "points"
                    poly = _points(entry["points"], 2 if section == "wall" else 3)
                    key = None  # the samplers' errors name their argument themselves
                    pts = (
                        sample_polyline(poly, dx, layers)
                        if section == "wall"
                        else sample_polygon(poly, dx, layers)
                    )
                key = None
                if motion is None:
                    world.add_boundary(pts, velocity=velocity, moving=moving)
                else:
                    world.add_boundary(pts, moving=moving, motion=motion)
            except (TypeError, ValueError) as e:
                msg = str(e)
                if isinstance(e, _KeyedError):
                    key = e.key
                    detail = f"{key}: {msg}"
                elif key is None:  # an error from the world: it names the argument itself
                    key = msg.split(":")[0] if msg.split(":")[0] in entry else None
                    detail = msg
                else:
                    detail = f"{key}: {msg}"
                raise SceneError(f"{where.where(section, i, key)}{label}.{detail}") from None
    probes = _probes(spec.get("probe", []), world, where)
    if probes:
        run["probes"] = probes
    changes = _changes(spec.get("change", []), world, where)
    if changes:
        run["changes"] = changes
    return world, run


#: What a [[change]] entry may set: the parameters a live world takes between steps.
CHANGE_KEYS = ("gravity", "body_force", "viscosity")


def _changes(entries: Any, world: SphWorld, where: _Locator) -> list[dict[str, Any]]:
    """The [[change]] entries as {"time", and the parameters it sets}, in time order, each
    checked by setting it, in that order, on a copy of the world (so that a value the world
    refuses fails here, naming its line, not in the middle of a run)."""
    if isinstance(entries, dict):
        entries = [entries]
    out: list[tuple[int, dict[str, Any]]] = []
    for i, entry in enumerate(entries):
        label = f"change[{i}]"
        if not isinstance(entry, dict):
            raise SceneError(f"{where.where('change', i, None)}{label}: must be a table")
        for key in entry:
            if key not in _KEYS["change"]:
                raise SceneError(
                    f"{where.where('change', i, key)}{label}.{key}: unknown key; known: time, "
                    f"{', '.join(CHANGE_KEYS)} (the parameters a running world takes)"
                )
        t = entry.get("time")
        if not (_is_number(t) and math.isfinite(t) and t > 0):
            at = where.where("change", i, "time" if "time" in entry else None)
            raise SceneError(
                f"{at}{label}.time: must be a positive number (simulated time), got {t!r}"
            )
        if not set(entry) - {"time"}:
            raise SceneError(
                f"{where.where('change', i, None)}{label}: sets nothing; give "
                + ", ".join(CHANGE_KEYS)
            )
        out.append((i, dict(entry)))
    out.sort(key=lambda c: c[1]["time"])  # stable: entries of one time in file order
    probe = copy.deepcopy(world) if out else world
    for i, change in out:
        for key, value in change.items():
            if key == "time":
                continue
            try:
                setattr(probe, key, value)
            except (TypeError, ValueError) as e:
                msg = str(e)
                detail = msg if msg.startswith(f"{key}:") else f"{key}: {msg}"
                raise SceneError(f"{where.where('change', i, key)}change[{i}].{detail}") from None
    return [c for _, c in out]


def advance(
    world: SphWorld,
    changes: list[dict[str, Any]],
    *,
    until: float | None = None,
    steps: int | None = None,
) -> None:
    """Steps `world` to time `until` (as ``step_until``) or by `steps` steps (a fixed dt),
    applying each of `changes` (a scene's ``run.get("changes", [])``) at its step: with
    a fixed dt the step boundary nearest its time (halves rounded up, as ``step_until``
    rounds), with an adaptive one exactly at its time (the steps before it land there).
    Changes whose step is where the world starts are applied there (again, if the call before
    ended on it or a checkpoint was saved there: setting a value in force changes nothing);
    those before it are taken as applied (a resumed run holds what they set)."""
    if (until is None) == (steps is None):
        raise TypeError("advance: give until or steps")
    fixed = world.time_step == "fixed"
    if steps is not None and not fixed:
        raise TypeError("advance: an adaptive world steps to a time: give until")
    ordered = sorted(changes, key=lambda c: c["time"])  # stable: one time's in their order
    if fixed:
        dt, first, start = world.dt, world.steps, world.time
        end = first + (
            steps if steps is not None else max(0, math.floor((until - start) / dt + 0.5))
        )
        for change in ordered:
            n = math.floor((change["time"] - start) / dt + 0.5)  # steps from the start
            if n < 0:
                continue  # before this call's start: applied
            if first + n > end:
                break
            world.step(first + n - world.steps)
            _apply_change(world, change)
        world.step(end - world.steps)
        return
    eps = 1e-9 * max(1.0, abs(world.time))
    for change in ordered:
        t = change["time"]
        if t < world.time - eps:
            continue  # before this call's start: applied
        if t > until + eps:
            break
        if t > world.time:
            world.step_until(t)
        _apply_change(world, change)
    world.step_until(until)


def _apply_change(world: SphWorld, change: dict[str, Any]) -> None:
    for key, value in change.items():
        if key != "time":
            setattr(world, key, value)


def _fluid_form(entry: dict[str, Any]) -> str:
    """Which form a [[fluid]] entry takes ("block", "polygon" or "file"); the key to name and
    a TypeError unless exactly one form's keys are given (the error's key is the first of the
    surplus or missing ones)."""
    given = [f for f, keys in _FLUID_FORMS.items() if keys & set(entry)]
    if len(given) != 1:
        raise _KeyedError(
            sorted(set(entry) & {"lower", "size", "points", "file"}) or ["lower"],
            "give one of lower and size (a block), points (a polygon) or file (particles), "
            f"got {', '.join(sorted(set(entry) - {'velocity'})) or 'none'}",
        )
    missing = _FLUID_FORMS[given[0]] - set(entry)
    if missing:
        raise _KeyedError(sorted(missing), "missing (a block needs lower and size)")
    return given[0]


class _KeyedError(TypeError):
    """A scene entry's error about the keys `keys` (the first is named)."""

    def __init__(self, keys: list[str], message: str):
        super().__init__(message)
        self.key = keys[0]


def _motion(entry: dict[str, Any], base: Path) -> dict[str, Any]:
    """A wall entry's motion law: as written, or ``{file = "name"}``, a CSV of rows t, vx, vy
    (optionally under a header; relative to the scene file), as a table. The core checks the
    law's numbers."""
    if "velocity" in entry:
        raise _KeyedError(["velocity"], "a wall with a motion law takes its velocity from it")
    m = entry["motion"]
    if not isinstance(m, dict):
        raise TypeError(f"must be a table (motion = {{sine = {{...}}}}), got {m!r}")
    if set(m) == {"file"}:
        f = m["file"]
        if not isinstance(f, str) or not f:
            raise TypeError(f"file: must be a file name, got {f!r}")
        path = Path(f) if Path(f).is_absolute() else base / f
        if not path.is_file():
            raise ValueError(f"file: {path}: no such file")
        table: list[list[float]] = []
        header = False
        for k, line in enumerate(path.read_text().splitlines(), 1):
            cells = [c.strip() for c in line.split("#", 1)[0].split(",")]
            if cells == [""]:
                continue
            numbers = [_number(c) for c in cells]
            if any(n is None for n in numbers):
                # one header line before the rows, naming columns (none of its cells a number)
                if table or header or any(n is not None for n in numbers):
                    raise ValueError(f"file: {path}:{k}: not a number: {line.strip()!r}")
                header = True
                continue
            if len(cells) != 3:
                raise ValueError(f"file: {path}:{k}: rows must be t, vx, vy")
            table.append([float(n) for n in numbers if n is not None])
        table = np.array(table, dtype=float)
        if table.ndim != 2 or table.shape[1] != 3:
            raise ValueError(f"file: {path}: rows must be t, vx, vy")
        return {"table": table.tolist()}
    return m


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def _fluid_file(
    entry: dict[str, Any], base: Path, velocity: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """The particles of a [[fluid]] file (relative to `base`), with the file's velocities, or
    else `velocity` for every particle."""
    from .io import read_particles

    f = entry["file"]
    if not isinstance(f, str) or not f:
        raise TypeError(f"must be a file name, got {f!r}")
    path = Path(f) if Path(f).is_absolute() else base / f
    try:
        pts, vel = read_particles(path)
    except FileNotFoundError as e:
        raise ValueError(str(e)) from None
    if vel is not None and "velocity" in entry:
        raise _KeyedError(
            ["velocity"], f"the file {path} has velocities of its own: give one or the other"
        )
    return pts, (np.tile(velocity, (len(pts), 1)) if vel is None else vel)


def _line(value: Any) -> np.ndarray:
    """The points of a probe's `line = {start = [x, y], end = [x, y], n = N}`: N >= 2 evenly
    spaced from start to end, both included. Errors start with the key they are about
    ("line: ...", "line.n: ...")."""
    if not isinstance(value, dict):
        raise TypeError("line: must be a table {start = [x, y], end = [x, y], n = N}")
    for key in value:
        if key not in _LINE_KEYS:
            raise TypeError(f"line.{key}: unknown key; known: {', '.join(sorted(_LINE_KEYS))}")
    missing = _LINE_KEYS - set(value)
    if missing:
        raise TypeError(f"line: missing {', '.join(sorted(missing))}")
    ends = []
    for key in ("start", "end"):
        try:
            ends.append(_pair(value[key], key))
        except TypeError as e:
            raise TypeError(f"line.{key}: {e}") from None
    n = value["n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise TypeError(f"line.n: must be an integer >= 2, got {n!r}")
    return np.linspace(ends[0], ends[1], n)


def _probes(entries: Any, world: SphWorld, where: _Locator) -> list[dict[str, Any]]:
    """The [[probe]] entries as {"name", "points" ([x, y] lists), "fields" (in the order of
    PROBE_FIELDS)}, each checked by sampling it once (so that a point the world's precision
    cannot hold or an unknown field fails here, not in the middle of a run)."""
    if isinstance(entries, dict):
        entries = [entries]
    out: list[dict[str, Any]] = []
    names: dict[str, int] = {}
    for i, entry in enumerate(entries):
        label = f"probe[{i}]"
        if not isinstance(entry, dict):
            raise SceneError(f"{where.where('probe', i, None)}{label}: must be a table")
        for key in entry:
            if key not in _KEYS["probe"]:
                raise SceneError(
                    f"{where.where('probe', i, key)}{label}.{key}: unknown key; "
                    f"known: {', '.join(sorted(_KEYS['probe']))}"
                )
        given = [k for k in ("points", "line") if k in entry]
        if len(given) != 1:
            what = "missing points or line" if not given else "give points or line, not both"
            raise SceneError(f"{where.where('probe', i, None)}{label}: {what}")
        key: str | None = given[0]
        try:
            points = _points(entry["points"], 1) if key == "points" else _line(entry["line"])
            key = "name"
            name = entry.get("name", f"probe{i}")
            if not isinstance(name, str) or not name:
                raise TypeError(f"must be a non-empty string, got {name!r}")
            if name in names:
                raise ValueError(f"{name!r} is already the name of probe[{names[name]}]")
            key = "fields"
            fields = entry.get("fields", list(PROBE_FIELDS))
            if isinstance(fields, str):
                fields = [fields]
            if isinstance(fields, list | tuple) and not fields:
                raise TypeError("must name at least one field")
            key = None
            world.sample(points, fields)  # the world's own checks, naming points or fields
        except (TypeError, ValueError) as e:
            msg = str(e)
            if key is None:  # the world's error names its argument (points or fields)
                key = msg.split(":")[0]
                if key == "points" and "line" in entry:
                    key, msg = "line", "line" + msg[len("points") :]
                detail = msg
            elif key == "line":  # _line's errors name the key themselves
                detail = msg
            else:
                detail = f"{key}: {msg}"
            raise SceneError(
                f"{where.where('probe', i, key if key in entry else None)}{label}.{detail}"
            ) from None
        names[name] = i
        out.append(
            {
                "name": name,
                "points": points.tolist(),
                "fields": [f for f in PROBE_FIELDS if f in fields],
            }
        )
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def run_options(
    run: Any, where: _Locator | None = None, time_step: str = "fixed"
) -> dict[str, Any]:
    """The [run] section of a scene, checked: every key known and every value usable for the
    world's `time_step` (errors name the file, line and key when `where` locates them)."""
    from .io import FORMATS

    where = where or _Locator(None, "<scene>")
    if not isinstance(run, dict):
        raise SceneError(f"{where.where('run', None, None)}[run] must be a table of options")
    for key, value in run.items():
        at = f"{where.where('run', None, key)}run.{key}"
        if key not in _KEYS["run"]:
            raise SceneError(f"{at}: unknown key; known: {', '.join(sorted(_KEYS['run']))}")
        if key in ("until", "frame_time"):
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise SceneError(f"{at}: must be a positive number (simulated time), got {value!r}")
        elif key in ("steps", "every"):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise SceneError(f"{at}: must be a whole number >= 1, got {value!r}")
        elif value not in FORMATS:  # format
            raise SceneError(f"{at}: must be one of {', '.join(FORMATS)}, got {value!r}")
    if "until" in run and "steps" in run:
        raise SceneError(
            f"{where.where('run', None, 'steps')}run.steps: give until or steps (the end of "
            "the run), not both"
        )
    if time_step == "adaptive":
        for key in ("steps", "every"):
            if key in run:
                raise SceneError(
                    f"{where.where('run', None, key)}run.{key}: with time_step = "
                    '"adaptive" steps vary in length: give until and frame_time (simulated '
                    "time between frames) instead"
                )
    elif "frame_time" in run:
        raise SceneError(
            f"{where.where('run', None, 'frame_time')}run.frame_time: is for time_step = "
            '"adaptive"; a fixed dt takes every (steps between frames)'
        )
    return dict(run)


def read_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    """The table and the text of TOML file `path`; SceneError naming the file if it cannot be
    read or parsed."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"{path}: cannot be read: {e}") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: {e}") from None


def load(path: str | Path):
    """A world and its run options from a TOML scene file (see :func:`build`)."""
    spec, text = read_toml(path)
    return build(spec, text, str(path))


#: Built-in scenes of `sloshy run NAME` built in Python: name -> (builder, run defaults,
#: description). The builder takes the keyword arguments of its function (and SphWorld's).
BUILTIN = {
    "dam-break": (
        lambda **kw: dam_break(**kw),
        {"until": 10.0, "every": 100},
        "dam break: a 16 x 16 column collapses in a 48 x 32 tank, 10 s",
    ),
    "hydrostatic": (
        lambda **kw: hydrostatic_tank(24, 16, 8, **kw),
        {"until": 5.0, "every": 100},
        "a 24 x 16 tank filled 8 deep, starting in hydrostatic equilibrium, 5 s",
    ),
    "sloshing": (
        lambda **kw: sloshing_tank(**kw),
        {"until": 10.0, "frame_time": 0.05},
        "a 1 m tank filled 0.5 m deep, shaken sideways 1 cm at a 1.5 s period, 10 s",
    ),
    "wave-maker": (
        lambda **kw: wave_maker(**kw),
        {"until": 10.0, "frame_time": 0.05},
        "a piston makes 7 cm waves at a 1.2 s period in a 6 m flume 0.5 m deep, 10 s",
    ),
}

#: The keyword arguments each built-in scene takes besides SphWorld's.
BUILTIN_ARGS = {
    "dam-break": ("res_x", "res_y", "fluid_width", "fluid_height", "wall_layers"),
    "hydrostatic": ("wall_layers", "start"),
    "sloshing": ("width", "height", "fluid_height", "amplitude", "period", "wall_layers"),
    "wave-maker": ("length", "depth", "height", "stroke", "period", "wall_layers", "start"),
}

_SCENE_FILES = Path(__file__).parent / "scene_files"


def scene_files() -> dict[str, Path]:
    """Built-in scenes that are scene files (`sloshy scenes NAME` prints one): name -> path."""
    return {p.stem: p for p in sorted(_SCENE_FILES.glob("*.toml"))}


def describe_scenes() -> dict[str, str]:
    """Every built-in scene's name and a line about it."""
    out = {name: entry[2] for name, entry in BUILTIN.items()}
    for name, path in scene_files().items():
        lines = path.read_text().splitlines()
        comment = " ".join(ln[1:].strip() for ln in lines if ln.startswith("#"))
        first = comment.split(". ")[0].rstrip(".")  # the first sentence
        out[name] = f"{first} (scene file {path.name})"
    return out


def resolve(scene: str, base: Path | None = None) -> Path | None:
    """The scene file that `scene` names: a built-in scene file, or a path (relative to `base`);
    None for a scene built in Python (BUILTIN). Raises SceneError if it is neither."""
    if scene in BUILTIN:
        return None
    files = scene_files()
    if scene in files:
        return files[scene]
    path = (base / scene) if base is not None else Path(scene)
    if not path.exists():
        known = ", ".join([*BUILTIN, *files])
        raise SceneError(f"{scene!r} is neither a built-in scene ({known}) nor a file")
    return path
