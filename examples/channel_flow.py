"""Channel flow: plane Poiseuille flow starting from rest, in a periodic channel.

A channel of width L = 1 between two no-slip walls, periodic along x (`periodic=(True,
False)`: the domain's width is the period), driven by a body force F = 8 along x
(`body_force`) against a viscosity nu = 1. From rest the flow develops into the parabola
u = F / (2 nu) y (L - y), centre speed 1; the velocity profiles on the way are compared with
the series solution of Morris, Fox & Zhu (1997). There is no free surface, so negative
pressures are kept (`clamp_pressure=False`), and the walls are Adami et al.'s (2012), whose
no-slip condition sits at the wall's face. The sound speed is 10 times the flow speed.

    python examples/channel_flow.py              # 40 rows, until t = 1, channel_flow.png
    python examples/channel_flow.py --quick      # 20 rows, until t = 0.1 (the tests)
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
from sloshy.validation.analytic import poiseuille_startup

WIDTH, NU, FORCE, C0, LAYERS = 1.0, 1.0, 8.0, 10.0, 3


def channel(rows: int) -> sloshy.SphWorld:
    """The channel at rest: `rows` rows of fluid between walls of LAYERS rows each."""
    dx = WIDTH / rows
    h = 1.3 * dx
    columns = max(10, math.ceil(3.05 * 2 * h / dx))  # the period: at least 3 support radii
    length, wall = columns * dx, LAYERS * dx
    w = sloshy.SphWorld(
        h=h,
        spacing=dx,
        rest_density=1.0,
        gravity=(0.0, 0.0),
        body_force=(FORCE, 0.0),
        viscosity=NU,
        sound_speed=C0,
        dt=min(0.25 * h / C0, 0.125 * h * h / NU),
        domain=(0.0, -wall, length, WIDTH + wall),
        periodic=(True, False),
        wall_model="adami",
        clamp_pressure=False,
    )
    w.add_boundary(sloshy.sample_lattice((0.0, -wall), (length, wall), dx))
    w.add_boundary(sloshy.sample_lattice((0.0, WIDTH), (length, wall), dx))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.0), (length, WIDTH), dx))
    return w


def profile(w: sloshy.SphWorld, rows: int) -> np.ndarray:
    """The mean x-velocity of the fluid particles in each row."""
    row = np.clip((w.positions[:, 1] / (WIDTH / rows)).astype(int), 0, rows - 1)
    u = np.bincount(row, weights=w.velocities[:, 0], minlength=rows)
    return u / np.maximum(np.bincount(row, minlength=rows), 1)


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Channel flow: Poiseuille flow from rest.")
    ap.add_argument("--quick", action="store_true", help="20 rows, until t = 0.1")
    ap.add_argument("--out", default=".", help="folder for channel_flow.png (default: here)")
    args = ap.parse_args(argv)
    rows = 20 if args.quick else 40
    times = (0.01, 0.03, 0.1) if args.quick else (0.02, 0.05, 0.1, 0.2, 1.0)

    w = channel(rows)
    y = (np.arange(rows) + 0.5) * WIDTH / rows
    fine = np.linspace(0.0, WIDTH, 101)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax_state, ax_u = fig.subplots(1, 2, width_ratios=[1, 1.6])
    errors = []
    for k, t in enumerate(times):
        w.step_until(t)
        u = profile(w, rows)
        ref = poiseuille_startup(y, w.time, WIDTH, FORCE, NU)
        errors.append(float(np.sqrt(np.mean((u - ref) ** 2))))  # the centre speed is 1
        colour = f"C{k}"
        ax_u.plot(poiseuille_startup(fine, w.time, WIDTH, FORCE, NU), fine, color=colour, lw=1)
        ax_u.plot(
            u, y, "o", color=colour, ms=3, label=f"t = {w.time:.2f}: RMS error {errors[-1]:.2%}"
        )
    f = frame_arrays(w)
    art = draw(
        ax_state, f["positions"], field_values(f, "speed"), f["kind"], "speed", w.spacing,
        0.0, 1.0,
    )  # fmt: skip
    fig.colorbar(art, ax=ax_state, label="speed")
    ax_state.set_title(f"one period of the channel at t = {w.time:.2f}")
    ax_u.set_xlabel("u (x-velocity), lines: series solution, dots: row means")
    ax_u.set_ylabel("y")
    ax_u.legend(fontsize="small", loc="upper right")
    path = Path(args.out) / "channel_flow.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)

    u = profile(w, rows)
    result = {
        "picture": str(path),
        "time": w.time,
        "max_error": max(errors),
        "centre_speed": float(np.interp(0.5 * WIDTH, y, u)),
        "centre_speed_reference": float(
            poiseuille_startup([0.5 * WIDTH], w.time, WIDTH, FORCE, NU)[0]
        ),
        "max_density_error": w.max_density_error(),
    }
    print(
        f"{rows} rows, {w.n_fluid} fluid particles, t = {w.time:.2f} ({w.steps} steps): "
        f"centre speed {result['centre_speed']:.4f} (series solution "
        f"{result['centre_speed_reference']:.4f}), largest RMS error {max(errors):.2%} "
        f"of the steady centre speed"
    )
    return result


if __name__ == "__main__":
    main()
