"""The wave scenes against linear potential theory (issue #14, item 2: a sloshing tank and a
piston wave maker among the built-in scenes, driven by motion laws the core evaluates).

- The sloshing tank (inside 1 m x 0.8 m, 0.5 m deep, shaken x(t) = A (cos(2 pi t / T) - 1),
  A = 1 cm, T = 1.5 s, from rest): the amplitude of the first sloshing mode, the free surface
  projected on cos(pi s / L), against the modal solution of a forced rectangular tank
  (scenes.sloshing_elevation's first term; Faltinsen & Timokha 2009, ch. 5). Over the first
  6 s its RMS difference may be 10 % of the theory's peak: the theory's first natural period
  moves by 0.64 dL / L with the tank's width L, and an SPH wall's face is only known to half
  a spacing (1 % of L: 0.6 % in period, a phase error of 0.2 rad after the five natural
  periods of 6 s, on the free mode, half the signal: 7 %), and the third-order terms linear
  theory leaves out are (k eta)^2 = 1.4 % at eta = 3.8 cm (the second-order ones go into the
  second mode, which the projection leaves out).
- The piston wave maker (a 6 m flume 0.5 m deep, stroke 5 cm, T = 1.2 s): the height of the
  progressive waves, the first harmonic fitted at the forcing frequency at gauges 1, 2 and 3 m
  from the piston, against Biesel's transfer function (scenes.piston_wave_height; Dean &
  Dalrymple 1991, sec. 6.3), in windows that end before the waves the far wall reflects are
  back (at the group velocity, 1.10 m/s: at 3 m after 8.2 s, at 2 m after 9.1 s). Each gauge
  may be 10 % off: the piston's near field (evanescent modes, exp(-k_1 x) with k_1 h = 2.65:
  0.5 % at 1 m), the third-order terms linear theory leaves out ((k H / 2)^2 = 1.2 %), and
  what the fit passes of the start's transient (the piston's acceleration jumps at t = 0; its
  long waves, at sqrt(g h) = 2.2 m/s, are back from the far wall within the windows), which
  spreads the gauges' heights by up to 4 % about their mean with the quintic spline.

The free surface is the top particle of a column (sloshing) or a strip (gauges): it lies half a
spacing below the surface, an offset that the elevation (the top now minus the top at rest)
removes.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import sloshy
from sloshy import scenes

G = 9.8
SOLVERS = ("wcsph", "delta_sph", "dfsph")
WALLS = ("summation", "adami")
KERNELS = ("cubic_spline", "wendland_c2", "quintic_spline")
EVERY_OPTION = pytest.mark.parametrize(
    ("solver", "wall", "kernel"), list(itertools.product(SOLVERS, WALLS, KERNELS))
)


def first_mode(t_end: float, every: float = 0.02, **kw) -> tuple[np.ndarray, np.ndarray]:
    """The built-in sloshing tank's first-mode amplitude (m) every `every` s up to t_end: the
    elevation of each column of the tank (its top particle above its top at rest) projected
    on cos(pi s / L), s from the left wall's face, in the tank's frame."""
    w = scenes.sloshing_tank(**kw)
    dx, width = w.spacing, kw.get("width", 1.0)
    amplitude, period = kw.get("amplitude", 0.01), kw.get("period", 1.5)
    face = scenes.default_wall_layers(w) * dx
    n = int(round(width / dx))
    shape = np.cos(math.pi * (np.arange(n) + 0.5) / n)

    def tops(shift: float) -> np.ndarray:
        x = w.positions
        column = np.clip(np.floor((x[:, 0] - shift - face) / dx).astype(int), 0, n - 1)
        out = np.full(n, -np.inf)
        np.maximum.at(out, column, x[:, 1])
        return out

    rest = tops(0.0)
    times, beta = [0.0], [0.0]
    for t in np.arange(every, t_end + 1e-9, every):
        w.step_until(t)
        shift = amplitude * (math.cos(2 * math.pi * w.time / period) - 1.0)
        times.append(w.time)
        beta.append(2.0 / n * float(np.sum((tops(shift) - rest) * shape)))
    return np.array(times), np.array(beta)


def first_mode_theory(t, width=1.0, depth=0.5, amplitude=0.01, period=1.5) -> np.ndarray:
    """The first term of scenes.sloshing_elevation: mode 1's amplitude."""
    return scenes.sloshing_elevation(t, width, depth, amplitude, period, G, modes=1)


def sloshing_error(**kw) -> float:
    """RMS difference of the first mode from linear theory over 6 s, over the theory's peak."""
    t, beta = first_mode(6.0, **kw)
    theory = first_mode_theory(t)
    return float(np.sqrt(np.mean((beta - theory) ** 2)) / np.abs(theory).max())


def test_the_modal_solution_is_that_of_its_equation():
    """Oracle for the oracle: scenes.sloshing_elevation against a direct integration of each
    mode's equation beta'' + w_n^2 beta = (w_n^2 / g)(4 L / (n pi)^2) x''(t) from rest, and
    its quasi-static limit, the tilt (a / g) L / 2 of the surface under a slow acceleration."""
    width, depth, amplitude, period = 1.0, 0.5, 0.01, 1.5
    w = 2 * math.pi / period
    dt, n_steps = 1e-4, 40_000
    total = np.zeros(n_steps + 1)
    for n in (1, 3, 5):
        k = n * math.pi / width
        wn2 = G * k * math.tanh(k * depth)
        c = (wn2 / G) * 4 * width / (n * math.pi) ** 2
        beta, vel = 0.0, 0.0
        out = [0.0]
        for i in range(n_steps):  # velocity Verlet on the forced oscillator
            t = i * dt
            acc = -wn2 * beta + c * (-amplitude * w * w * math.cos(w * t))
            vel_half = vel + 0.5 * dt * acc
            beta += dt * vel_half
            acc = -wn2 * beta + c * (-amplitude * w * w * math.cos(w * (t + dt)))
            vel = vel_half + 0.5 * dt * acc
            out.append(beta)
        total += np.array(out)
    t = np.arange(n_steps + 1) * dt
    np.testing.assert_allclose(
        scenes.sloshing_elevation(t, width, depth, amplitude, period, G, modes=3), total, atol=2e-6
    )
    # a slow shake: the surface tilts to the quasi-static slope, whose elevation at the wall
    # is (a / g) L / 2 with a the tank's acceleration: the part of the response in phase with
    # the forcing (over whole periods; the free modes, 40 times faster, average out)
    slow = 50.0
    t = np.linspace(0.0, 5 * slow, 250_001)
    eta = scenes.sloshing_elevation(t, width, depth, amplitude, slow, G)
    in_phase = 2.0 * np.mean(eta * np.cos(2 * math.pi * t / slow))
    a = amplitude * (2 * math.pi / slow) ** 2
    assert in_phase == pytest.approx(-(a / G) * width / 2, rel=1e-2)


def test_the_sloshing_tank_follows_linear_theory():
    """The built-in sloshing tank at its defaults (delta-SPH, Adami walls, quintic spline):
    its first mode within 10 % RMS of linear theory over 6 s (the tolerance: module docs)."""
    assert sloshing_error() < 0.10


def _built_or_refused(build, code: str) -> sloshy.SphWorld | None:
    """The scene, or None when it is refused before the first step with a reason under
    pre-flight `code` or the tank's (tank_at_rest) that names a setting that works."""
    try:
        return build()
    except sloshy.PreflightError as e:
        ((found, why),) = e.findings
        assert found in (code, "tank_at_rest"), e.findings
        assert "use " in why, why
        return None


@pytest.mark.slow
@EVERY_OPTION
def test_every_sloshing_option_is_right_or_refused(solver, wall, kernel):
    kw = dict(solver=solver, wall_model=wall, kernel=kernel)
    if _built_or_refused(lambda: scenes.sloshing_tank(preflight="error", **kw), "sloshing"):
        assert sloshing_error(**kw) < 0.10


GAUGES = ((1.0, 3.0, 9.0), (2.0, 4.0, 8.8), (3.0, 5.0, 8.0))  # x, and the fit's window (s)


def wave_heights(**kw) -> list[float]:
    """The first-harmonic wave height at each gauge of GAUGES (x from the piston's rest
    position): the elevation (the top particle of a strip 4 spacings wide above its top at
    rest) sampled every 0.02 s, fitted with a cos(w t) + b sin(w t) + c over the gauge's
    window; the height is 2 sqrt(a^2 + b^2). The windows start once the wave train has
    passed the gauge (the front travels at the group velocity, 1.10 m/s, behind the
    leading long waves) and end before the far wall's reflection is back."""
    w = scenes.wave_maker(**kw)
    dx, period = w.spacing, kw.get("period", 1.2)
    x = w.positions
    strips = [np.abs(x[:, 0] - g) < 2 * dx for g, _, _ in GAUGES]
    rest = [x[s, 1].max() for s in strips]
    end = max(b for _, _, b in GAUGES)
    times, eta = [], []
    for t in np.arange(0.02, end + 1e-9, 0.02):
        w.step_until(t)
        x = w.positions
        times.append(w.time)
        eta.append([x[np.abs(x[:, 0] - g) < 2 * dx, 1].max() - r for (g, _, _), r in
                    zip(GAUGES, rest, strict=True)])  # fmt: skip
    times, eta = np.array(times), np.array(eta)
    om = 2 * math.pi / period
    heights = []
    for k, (_, a, b) in enumerate(GAUGES):
        sel = (times >= a) & (times <= b)
        fit = np.column_stack(
            [np.cos(om * times[sel]), np.sin(om * times[sel]), np.ones(sel.sum())]
        )
        c, *_ = np.linalg.lstsq(fit, eta[sel, k], rcond=None)
        heights.append(2 * math.hypot(c[0], c[1]))
    return heights


def _biesel(**kw) -> float:
    return scenes.piston_wave_height(kw.get("stroke", 0.05), kw.get("period", 1.2), 0.5, G)


def test_a_coarser_wave_maker_makes_biesels_waves():
    """The wave maker at spacing 0.025 (20 particles per depth; 30 s of wall time, the
    default 0.02 is a slow test): its waves within 10 % of Biesel's at each gauge (measured
    -6.8, -1.9, -0.9 %; at 0.05, 10 particles per depth, the far gauge is 9.5 % low)."""
    for height in wave_heights(spacing=0.025):
        assert height == pytest.approx(_biesel(), rel=0.10)


@pytest.mark.slow
def test_the_wave_maker_makes_biesels_waves():
    """The built-in wave maker at its defaults (delta-SPH, Adami walls, quintic spline)."""
    for height in wave_heights():
        assert height == pytest.approx(_biesel(), rel=0.10)


@pytest.mark.slow
@EVERY_OPTION
def test_every_wave_option_is_right_or_refused(solver, wall, kernel):
    kw = dict(solver=solver, wall_model=wall, kernel=kernel)
    if _built_or_refused(lambda: scenes.wave_maker(preflight="error", **kw), "waves"):
        for height in wave_heights(**kw):
            assert height == pytest.approx(_biesel(), rel=0.10)


@pytest.mark.parametrize(
    ("build", "code", "match"),
    [
        (scenes.sloshing_tank, "sloshing", "the cubic spline .* damps the sloshing"),
        (scenes.wave_maker, "waves", "the cubic spline .* damps the waves"),
    ],
)
def test_the_cubic_spline_is_refused_in_the_wave_scenes_with_the_reason(build, code, match):
    with pytest.raises(sloshy.PreflightError, match=match) as e:
        build(kernel="cubic_spline", preflight="error")
    assert e.value.findings[0][0] == code and 'kernel="quintic_spline"' in e.value.findings[0][1]
    with pytest.warns(sloshy.PreflightWarning, match=match) as caught:
        build(kernel="cubic_spline")
    # the warning points at the call of the builder (here), however deep the builders go
    assert {w.filename for w in caught} == {__file__}


@pytest.mark.parametrize(
    ("build", "kw", "name"),
    [
        (scenes.sloshing_tank, {"amplitude": float("nan")}, "amplitude"),
        (scenes.sloshing_tank, {"period": 0.0}, "period"),
        (scenes.sloshing_tank, {"width": -1.0}, "width"),
        (scenes.sloshing_tank, {"fluid_height": 0.9}, "fluid_height"),
        (scenes.wave_maker, {"stroke": -0.01}, "stroke"),
        (scenes.wave_maker, {"depth": 0.51}, "depth"),
        (scenes.wave_maker, {"height": 0.4}, "height"),
        (scenes.wave_maker, {"start": "flat"}, "start"),
    ],
)
def test_bad_wave_scene_arguments_are_named(build, kw, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        build(**kw)


def test_sloshy_runs_the_wave_scenes(tmp_path, capsys):
    """Both are built-in scenes of the command line, run with their run defaults (frames
    every 0.05 s of simulated time) and keyword arguments."""
    from sloshy.cli import main

    for name in ("sloshing", "wave-maker"):
        out = tmp_path / name
        assert main(["run", name, "--until", "0.1", "--out", str(out), "--no-render"]) == 0
        frames = sloshy.io.read_frames(out)
        assert [round(f["time"], 9) for f in frames] == [0.0, 0.05, 0.1]
    assert "sloshing" in scenes.describe_scenes() and "wave-maker" in scenes.describe_scenes()
    capsys.readouterr()
    for name, func in (("sloshing", "sloshing_tank"), ("wave-maker", "wave_maker")):
        assert main(["scenes", name]) == 0
        assert f"help(sloshy.scenes.{func})" in capsys.readouterr().out
        assert callable(getattr(scenes, func))


@pytest.mark.slow
def test_the_artificial_viscosity_holds_in_the_wave_scenes():
    """viscosity_model="artificial" (alpha 0.01) at the scenes' other defaults: the sloshing
    within 10 % RMS (measured 5.1 %), the waves within 10 % of Biesel's at every gauge
    (measured -6.9, -3.2, -4.0 %)."""
    assert sloshing_error(viscosity_model="artificial") < 0.10
    for height in wave_heights(viscosity_model="artificial"):
        assert height == pytest.approx(_biesel(), rel=0.10)
