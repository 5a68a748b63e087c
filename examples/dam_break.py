"""Dam break: a 16 x 16 column of water collapses in a 48 x 32 tank.

The built-in scene `sloshy.scenes.dam_break()` (what `sloshy run dam-break` runs), stepped
for 3 s of simulated time: three snapshots coloured by speed, and the surge front against the
experiments of Martin & Moyce (1952) for a square column, in their units (front Z = z / a
from the back wall, time T = t sqrt(g / a), a = 16 m the column's width).

    python examples/dam_break.py                 # 3 s, writes dam_break.png
    python examples/dam_break.py --quick         # 0.1 s (what the tests run)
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
from sloshy.validation.cases import martin_moyce


def snapshot(ax, w: sloshy.SphWorld, field: str, vmin: float, vmax: float):
    """Draws the world now on `ax`: fluid coloured by `field`, walls in grey."""
    f = frame_arrays(w)
    art = draw(ax, f["positions"], field_values(f, field), f["kind"], field, w.spacing, vmin, vmax)
    ax.set_title(f"t = {w.time:.2f} s")
    return art


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Dam break: a column of water collapses.")
    ap.add_argument("--quick", action="store_true", help="a short run (0.1 s)")
    ap.add_argument("--out", default=".", help="folder for dam_break.png (default: here)")
    args = ap.parse_args(argv)
    t_end = 0.1 if args.quick else 3.0

    w = sloshy.scenes.dam_break()  # h = dx = 0.5, c0 = 980 m/s, dt = 5e-4 s, 2 wall layers
    a = 16.0  # the column's width (and height)
    back = w.positions[:, 0].min() - 0.5 * w.spacing  # the back wall's face, x = 1
    g = abs(w.gravity[1])
    mass0 = w.total_mass()

    fig = Figure(figsize=(11, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.1])
    snapshots = [t_end * f for f in (0.15, 0.4, 1.0)]
    times, fronts = [0.0], [1.0]
    panels = []
    while w.time < t_end - 1e-9:
        w.step_until(min(t_end, w.time + 0.02))
        times.append(w.time)
        fronts.append((w.positions[:, 0].max() + 0.5 * w.spacing - back) / a)
        if len(panels) < len(snapshots) and w.time >= snapshots[len(panels)] - 1e-9:
            panels.append(fig.add_subplot(grid[0, len(panels)]))
            art = snapshot(panels[-1], w, "speed", 0.0, 20.0)
    fig.colorbar(art, ax=panels, label="speed (m/s)")

    # the front until it reaches the far wall (x = 47, Z = 2.875)
    T = np.array(times) * math.sqrt(g / a)
    Z = np.array(fronts)
    free = Z < (w.domain[2] - 1.0 - back) / a - 0.05
    exp = martin_moyce()["square"]["front"]
    exp = exp[(exp[:, 0] <= T[free].max()) & (exp[:, 1] <= Z[free].max())]
    error = float(np.mean(np.abs(np.interp(exp[:, 0], T, Z) - exp[:, 1]))) if len(exp) else 0.0
    ax = fig.add_subplot(grid[1, :])
    ax.plot(T, Z, label="sloshy, default dam break (32 particles per width)")
    ax.plot(*exp.T, "o", color="k", label="Martin & Moyce (1952), square column")
    ax.axhline((w.domain[2] - 1.0 - back) / a, color="0.6", ls=":", label="the far wall")
    ax.set_xlabel("T = t sqrt(g / a)")
    ax.set_ylabel("front Z = z / a")
    ax.legend(loc="upper left")
    path = Path(args.out) / "dam_break.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)

    result = {
        "picture": str(path),
        "time": w.time,
        "front": float(Z[-1]),
        "front_error": error,
        "kinetic_energy": w.kinetic_energy(),
        "max_density_error": w.max_density_error(),
        "mass_change": w.total_mass() / mass0 - 1.0,
    }
    print(
        f"t = {w.time:.2f} s, {w.steps} steps: front Z = {result['front']:.3f}, "
        f"mean |Z - Z_exp| = {error:.3f} over {len(exp)} points, "
        f"kinetic energy {result['kinetic_energy']:.4g} J/m, "
        f"largest density error {result['max_density_error']:.2%}"
    )
    return result


if __name__ == "__main__":
    main()
