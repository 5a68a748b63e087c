"""Probe: pressure along the floor and velocity at two gauges, sampled from the fluid.

The built-in scene file `obstacle` (a 12 x 16 column collapsing along a 40 x 24 tank onto a
wedge, under a baffle) defines two probes: a line of 39 points 0.25 m above the floor, which
samples pressure, and two gauges, which sample velocity and density. `SphWorld.sample`
evaluates the fluid's fields at any points as Shepard-normalised kernel interpolants over the
fluid particles (NaN where no fluid particle is within the kernel's support); here it runs
every 0.02 s, as `sloshy run` does for probes.csv at every frame. The picture shows the floor
pressure over space and time: the column's hydrostatic load, the surge running along the
floor, its impact on the wedge.

    python examples/probe.py                     # 4 s, writes probe.png
    python examples/probe.py --quick             # 0.2 s (what the tests run)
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


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Probe: fields sampled at points.")
    ap.add_argument("--quick", action="store_true", help="a short run (0.2 s)")
    ap.add_argument("--out", default=".", help="folder for probe.png (default: here)")
    args = ap.parse_args(argv)
    t_end = 0.2 if args.quick else 4.0

    w, run = sloshy.scenes.load(sloshy.scenes.scene_files()["obstacle"])
    probes = {p["name"]: np.array(p["points"]) for p in run["probes"]}
    floor, gauges = probes["floor"], probes["gauges"]
    at = int(np.argmin(np.abs(floor[:, 0] - 5.0)))  # the floor point at x = 5
    rho_g = w.rest_density * abs(w.gravity[1])
    times, pressure, speed, head = [], [], [], []
    snapshot = None
    while w.time < t_end - 1e-9:
        w.step(10)  # every 5 ms
        times.append(w.time)
        pressure.append(w.sample(floor, fields="pressure")["pressure"])
        v = w.sample(gauges, fields="velocity")["velocity"]
        speed.append(np.linalg.norm(v, axis=1))  # NaN while no fluid is near a gauge
        x = w.positions
        above = x[np.abs(x[:, 0] - floor[at, 0]) < w.spacing, 1]
        depth = above.max() + 0.5 * w.spacing - floor[at, 1] if len(above) else 0.0
        head.append(rho_g * depth)  # the hydrostatic pressure of the water above x = 5
        if snapshot is None and w.time >= 0.3 * t_end - 1e-9:
            snapshot = frame_arrays(w)
    t, p, s, head_a = np.array(times), np.array(pressure), np.array(speed), np.array(head)
    # a weakly-compressible fluid's pressure carries sound waves: averages over 0.1 s
    window = 20
    bins = max(1, len(t) // window)
    chunks = p[: bins * window].reshape(bins, -1, len(floor))
    wet = np.isfinite(chunks).sum(axis=1)  # samples with fluid at the point, per window
    p_mean = np.where(wet > 0, np.nansum(chunks, axis=1) / np.maximum(wet, 1), np.nan)
    t_mean = t[: bins * window].reshape(bins, -1).mean(axis=1)

    fig = Figure(figsize=(12, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.1], width_ratios=[1.3, 1, 1])
    ax_state = fig.add_subplot(grid[0, 0])
    f = snapshot
    art = draw(
        ax_state, f["positions"], field_values(f, "speed"), f["kind"], "speed", w.spacing,
        0.0, 20.0,
    )  # fmt: skip
    fig.colorbar(art, ax=ax_state, label="speed (m/s)")
    ax_state.plot(*floor.T, ".", color="C3", ms=3, label="floor probe")
    ax_state.plot(*gauges.T, "x", color="C1", ms=8, mew=2, label="gauges")
    ax_state.legend(loc="upper right", fontsize="small")
    ax_state.set_title(f"t = {f['time']:.2f} s")
    ax_p = fig.add_subplot(grid[0, 1])
    ax_p.plot(t, p[:, at] / 1e3, color="0.75", lw=0.6, label="sampled every 5 ms")
    ax_p.plot(t_mean, p_mean[:, at] / 1e3, "o-", ms=3, label="mean over 0.1 s")
    ax_p.plot(t, head_a / 1e3, "k--", label="rho0 g (depth above)")
    ax_p.set_xlabel("time (s)")
    ax_p.set_ylabel(f"pressure at x = {floor[at, 0]:g} m (kPa)")
    ax_p.legend(fontsize="small")
    ax_gauge = fig.add_subplot(grid[0, 2])
    for k, g in enumerate(gauges):
        ax_gauge.plot(t, s[:, k], label=f"speed at ({g[0]:g}, {g[1]:g})")
    ax_gauge.set_xlabel("time (s)")
    ax_gauge.set_ylabel("m/s (gaps: no fluid there)")
    ax_gauge.legend(fontsize="small")
    ax_floor = fig.add_subplot(grid[1, :])
    image = ax_floor.pcolormesh(
        floor[:, 0], t_mean, np.ma.masked_invalid(p_mean) / 1e3, vmin=0.0, vmax=200.0,
        shading="nearest",
    )  # fmt: skip
    fig.colorbar(image, ax=ax_floor, label="floor pressure, mean over 0.1 s (kPa); blank: dry")
    ax_floor.set_xlabel("x (m) along the floor probe")
    ax_floor.set_ylabel("time (s)")
    path = Path(args.out) / "probe.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)

    result = {
        "picture": str(path),
        "time": w.time,
        "pressure_at_5": float(np.mean(p[:, at])),  # wet throughout
        "hydrostatic_at_5": float(np.mean(head_a)),
        "peak_mean_pressure": float(np.nanmax(p_mean)),
        "max_gauge_speed": float(np.nanmax(s)) if np.isfinite(s).any() else 0.0,
    }
    print(
        f"t = {w.time:.2f} s: mean pressure at x = {floor[at, 0]:g} m "
        f"{result['pressure_at_5'] / 1e3:.1f} kPa (rho0 g depth: "
        f"{result['hydrostatic_at_5'] / 1e3:.1f}); highest 0.1 s mean on the floor "
        f"{result['peak_mean_pressure'] / 1e3:.1f} kPa; fastest at a gauge "
        f"{result['max_gauge_speed']:.2f} m/s"
    )
    return result


if __name__ == "__main__":
    main()
