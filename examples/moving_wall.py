"""Moving wall: a piston wave maker at one end of a 30 m flume.

A vertical paddle of wall particles added with a sine motion law pushes water 4 m deep back
and forth, x_p(t) = A (1 - cos(omega t)) (the law's A (sin(omega t + phase) - sin(phase)) with
phase = -pi/2), stroke 2A = 0.2 m, period 2 s: the core moves it every step, to round-off on
the law (a path of any other shape is a table of velocities, `motion={"table": [[t, vx, vy],
...]}`, or `set_boundary_velocity` between steps). Waves of this period are about 6 m long, and
their energy travels at about 1.6 m/s; three wave gauges (the water level from the highest fluid
particle there) record them as they arrive, and the largest crest-to-trough height at the
first gauge is compared with the linear theory of a piston wave maker.

    python examples/moving_wall.py               # 8 s, writes moving_wall.png
    python examples/moving_wall.py --quick       # 0.4 s (what the tests run)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import sloshy
from sloshy.io import frame_arrays
from sloshy.plotting import draw, field_values

LENGTH, HEIGHT, DEPTH, DX = 30.0, 8.0, 4.0, 0.25
STROKE, PERIOD = 0.2, 2.0
GAUGES = (4.0, 8.0, 12.0)


def piston_wave_height(g: float) -> float:
    """Linear theory of a piston wave maker (Biesel): the height H of the waves it makes,
    H / stroke = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd), k from omega^2 = g k tanh(kd)."""
    omega, k = 2 * math.pi / PERIOD, 1.0
    for _ in range(50):  # Newton on the dispersion relation
        f = g * k * math.tanh(k * DEPTH) - omega**2
        df = g * math.tanh(k * DEPTH) + g * k * DEPTH / math.cosh(k * DEPTH) ** 2
        k -= f / df
    kd = k * DEPTH
    return STROKE * 2 * (math.cosh(2 * kd) - 1) / (math.sinh(2 * kd) + 2 * kd)


def flume() -> tuple[sloshy.SphWorld, np.ndarray, float]:
    """The flume at rest, the paddle's boundary indices, and the floor's height."""
    w = sloshy.SphWorld(
        h=DX,
        viscosity=0.01,
        sound_speed=60.0,  # about 10 sqrt(g d): the waves' speed is at most sqrt(g d)
        dt=2e-3,
        domain=(0.0, 0.0, LENGTH, HEIGHT),
    )
    layers = sloshy.scenes.default_wall_layers(w)
    w.add_boundary(sloshy.sample_box_walls((0.0, 0.0), (LENGTH, HEIGHT), DX, layers))
    floor = layers * DX
    face = floor + 1.0  # the paddle's face, 1 m from the back wall
    paddle = w.add_boundary(
        sloshy.sample_lattice((face - layers * DX, floor), (layers * DX, 2 * DEPTH), DX),
        motion={"sine": {"amplitude": (STROKE / 2, 0.0), "period": PERIOD, "phase": -math.pi / 2}},
    )
    w.add_fluid(sloshy.sample_lattice((face, floor), (LENGTH - floor - face, DEPTH), DX))
    return w, paddle, floor


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Moving wall: a piston wave maker.")
    ap.add_argument("--quick", action="store_true", help="a short run (0.4 s)")
    ap.add_argument("--out", default=".", help="folder for moving_wall.png (default: here)")
    args = ap.parse_args(argv)
    t_end = 0.4 if args.quick else 8.0

    w, paddle, floor = flume()
    omega = 2 * math.pi / PERIOD
    x0 = w.boundary_positions[paddle, 0].copy()
    times, levels, strokes = [], [], []
    while w.time < t_end - 1e-9:
        w.step(10)  # a gauge reading every 0.02 s
        x = w.positions
        row = []
        for g in GAUGES:
            near = np.abs(x[:, 0] - g) < DX
            row.append(x[near, 1].max() + 0.5 * DX - floor - DEPTH if near.any() else np.nan)
        times.append(w.time)
        levels.append(row)
        strokes.append(float(np.mean(w.boundary_positions[paddle, 0] - x0)))
    levels_a = np.array(levels)

    fig = Figure(figsize=(11, 6), layout="constrained")
    FigureCanvasAgg(fig)
    ax_state, ax_gauges = fig.subplots(2, 1, height_ratios=[1, 1.1])
    f = frame_arrays(w)
    art = draw(
        ax_state, f["positions"], field_values(f, "speed"), f["kind"], "speed", DX, 0.0, 0.6,
        bounds=(np.array([0.0, 0.0]), np.array([LENGTH, 2 * DEPTH])),
    )  # fmt: skip
    for g in GAUGES:
        ax_state.axvline(g, color="C3", lw=0.8, ls="--")
    fig.colorbar(art, ax=ax_state, label="speed (m/s)")
    ax_state.set_title(f"t = {w.time:.1f} s; dashed: the wave gauges")
    ax_gauges.plot(times, strokes, color="0.5", label="paddle displacement (m)")
    for k, g in enumerate(GAUGES):
        ax_gauges.plot(times, levels_a[:, k], color=f"C{k}", label=f"water level at x = {g:g} m")
    ax_gauges.set_xlabel("time (s)")
    ax_gauges.set_ylabel("m")
    ax_gauges.legend(fontsize="small", loc="upper left")
    path = Path(args.out) / "moving_wall.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)

    first = levels_a[np.array(times) > PERIOD, 0]  # after the first period
    theory = piston_wave_height(abs(w.gravity[1]))
    result = {
        "picture": str(path),
        "time": w.time,
        "paddle_displacement": strokes[-1],
        "paddle_expected": 0.5 * STROKE * (1 - math.cos(omega * w.time)),
        "wave_height": float(np.nanmax(first) - np.nanmin(first)) if len(first) else 0.0,
        "wave_height_theory": theory,
        "max_density_error": w.max_density_error(),
    }
    print(
        f"t = {w.time:.1f} s, {w.n_fluid} fluid particles: paddle at "
        f"{result['paddle_displacement']:+.3f} m (prescribed {result['paddle_expected']:+.3f}), "
        f"wave height at x = {GAUGES[0]:g} m: {result['wave_height']:.3f} m "
        f"(linear theory {theory:.3f} m)"
    )
    return result


if __name__ == "__main__":
    main()
