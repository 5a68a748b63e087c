"""Tank at rest: water 8 m deep in a 24 x 16 tank, started two ways.

The built-in scene `hydrostatic` (`sloshy.scenes.hydrostatic_tank(24, 16, 8)`: delta-SPH and
Adami walls, the scene's defaults), run for 10 s from its default hydrostatic start (each row
compressed to the density of its depth) and from the uncompressed lattice with gravity
ramped in over 1 s. At rest the pressure is hydrostatic, p = rho0 g (H - y) below the free
surface H; the fluid's pressure is sampled on a grid of points (`SphWorld.sample`), averaged
along each row and compared with it. The square lattice is not the arrangement SPH
particles settle into under load: they rearrange, which shows as a bump of kinetic energy
that then decays.

    python examples/tank_at_rest.py              # 10 s, writes tank_at_rest.png
    python examples/tank_at_rest.py --quick      # 0.5 s (what the tests run)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import sloshy
from sloshy.io import frame_arrays
from sloshy.plotting import draw, field_values

RAMP = 1.0  # s over which gravity ramps in, for the lattice start


def row_pressure(w: sloshy.SphWorld, ys: np.ndarray) -> np.ndarray:
    """The fluid's pressure at heights `ys`, averaged over x away from the side walls."""
    xs = np.arange(2.0, 22.0 + 1e-9, 0.25)
    x, y = np.meshgrid(xs, ys)
    p = w.sample(np.column_stack([x.ravel(), y.ravel()]), fields="pressure")["pressure"]
    return np.nanmean(p.reshape(x.shape), axis=1)


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Tank at rest: the hydrostatic pressure.")
    ap.add_argument("--quick", action="store_true", help="a short run (0.5 s)")
    ap.add_argument("--out", default=".", help="folder for tank_at_rest.png (default: here)")
    args = ap.parse_args(argv)
    t_end = 0.5 if args.quick else 10.0

    solvers = {"hydrostatic": "hydrostatic start", "lattice": "lattice start, ramp"}
    worlds = {
        "hydrostatic": sloshy.scenes.hydrostatic_tank(24, 16, 8),
        "lattice": sloshy.scenes.hydrostatic_tank(24, 16, 8, start="lattice", ramp_time=RAMP),
    }
    w0 = worlds["lattice"]
    floor = w0.positions[:, 1].min() - 0.5 * w0.spacing  # the floor's face, y = 1
    surface = w0.positions[:, 1].max() + 0.5 * w0.spacing  # the free surface H = 9
    history = {s: ([], []) for s in solvers}
    while w0.time < t_end - 1e-9:
        t = min(t_end, w0.time + 0.05)
        for s, w in worlds.items():
            w.step_until(t)
            history[s][0].append(w.time)
            history[s][1].append(w.kinetic_energy())

    ys = np.arange(floor + 0.25, surface - 0.25 + 1e-9, 0.25)

    def reference(w: sloshy.SphWorld) -> tuple[np.ndarray, float]:
        """rho0 g (H - y) for the gravity acting now, and its value on the floor."""
        ramp = min(1.0, w.time / w.ramp_time) if w.ramp_time > 0 else 1.0
        g = abs(w.gravity[1]) * ramp
        return w.rest_density * g * (surface - ys), w.rest_density * g * (surface - floor)

    _, scale = reference(w0)

    fig = Figure(figsize=(12, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax_state, ax_p, ax_ke = fig.subplots(1, 3, width_ratios=[1.5, 1, 1])
    f = frame_arrays(w0)
    art = draw(
        ax_state, f["positions"], field_values(f, "pressure"), f["kind"], "pressure",
        w0.spacing, 0.0, scale,
    )  # fmt: skip
    fig.colorbar(art, ax=ax_state, label="pressure (Pa)", shrink=0.8)
    ax_state.set_title(f"lattice start at t = {w0.time:.1f} s")
    ax_p.plot(reference(w0)[0] / 1e3, ys, "k--", label="rho0 g (H - y)")
    errors = {}
    for s, w in worlds.items():
        p = row_pressure(w, ys)
        want, floor_p = reference(w)
        errors[s] = float(np.sqrt(np.mean((p - want) ** 2)) / floor_p)
        ax_p.plot(p / 1e3, ys, label=f"{solvers[s]}: RMS error {errors[s]:.2%}")
        ax_ke.semilogy(*history[s], label=solvers[s])
    ax_p.set_xlabel("pressure (kPa), mean over x")
    ax_p.set_ylabel("height y (m)")
    ax_p.legend(fontsize="small")
    ax_ke.axvline(RAMP, color="0.6", ls=":", label="ramped gravity fully in")
    ax_ke.set_xlabel("time (s)")
    ax_ke.set_ylabel("kinetic energy (J/m)")
    ax_ke.legend(fontsize="small")
    path = Path(args.out) / "tank_at_rest.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)

    result: dict[str, float | str] = {"picture": str(path), "time": w0.time}
    for s, w in worlds.items():
        top = np.sort(w.positions[:, 1])[-44:].mean() + 0.5 * w.spacing  # the top row
        result[f"{s}_pressure_error"] = errors[s]
        result[f"{s}_surface"] = float(top)
        result[f"{s}_kinetic_energy"] = w.kinetic_energy()
        print(
            f"{solvers[s]:19s} t = {w.time:.1f} s: pressure RMS error {errors[s]:.2%} of "
            f"rho0 g H, surface at {top:.3f} m (started at {surface}), "
            f"kinetic energy {w.kinetic_energy():.3g} J/m"
        )
    return result


if __name__ == "__main__":
    main()
