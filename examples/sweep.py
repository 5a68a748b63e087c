"""Sweep: the dam break at three resolutions and two viscosities, on Dask.

A sweep file names a scene and the parameters to vary; `sloshy.sweep.run_sweep` runs every
combination on a Dask cluster (here an embedded one: two workers, as threads, since a step
releases the GIL) and collects one row per run into a table (`sloshy sweep FILE` does the
same from the command line). Here the built-in dam break runs for 1 s with the smoothing
length (and with it the particle spacing) h = 1, 0.5 and 0.25 m, with and without
viscosity, all at dt = 2.5e-4 s (stable at the finest h); the picture shows how far the
front got, and what each run cost.

    python examples/sweep.py                     # 6 runs of 1 s, writes sweep.png, sweep.csv
    python examples/sweep.py --quick             # 4 runs of 0.05 s (what the tests run)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sloshy.sweep import run_sweep

SWEEP = """\
[sweep]
scene = "dam-break"           # a built-in scene, or a scene file
until = {until!s:<18}# simulated seconds per run
out = "sweep.csv"             # the table (or .parquet)

[grid]                        # every combination of these
"world.h" = {sizes}
"world.viscosity" = [0.0, 0.08]
"world.dt" = [2.5e-4]         # one value: the same in every run
"""


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Sweep: the dam break over resolution and viscosity.")
    ap.add_argument("--quick", action="store_true", help="4 short runs (0.05 s)")
    ap.add_argument("--out", default=".", help="folder for sweep.png and sweep.csv (default: here)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sizes = [1.0, 0.5] if args.quick else [1.0, 0.5, 0.25]
    sweep_file = out / "sweep.toml"
    sweep_file.write_text(SWEEP.format(until=0.05 if args.quick else 1.0, sizes=sizes))

    rows, table = run_sweep(sweep_file, workers=2, processes=False, progress=False)
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"{len(failed)} runs failed: {failed[0]['error']}")

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_front, ax_cost = fig.subplots(1, 2)
    for nu in (0.0, 0.08):
        runs = sorted((r for r in rows if r["world.viscosity"] == nu), key=lambda r: -r["world.h"])
        per_width = [16.0 / r["world.h"] for r in runs]  # particles across the column
        label = f"viscosity {nu:g} m^2/s"
        ax_front.plot(per_width, [r["front_x"] for r in runs], "o-", label=label)
        ax_cost.plot([r["n_fluid"] for r in runs], [r["wall_s"] for r in runs], "o-", label=label)
    ax_front.set_xscale("log")
    ax_front.set_xticks(per_width, [f"{v:g}" for v in per_width])
    ax_front.minorticks_off()
    ax_front.set_xlabel("particles across the column (16 m / h)")
    ax_front.set_ylabel(f"front x (m) at t = {rows[0]['sim_time']:.2f} s")
    ax_front.legend()
    ax_cost.set_xlabel("fluid particles")
    ax_cost.set_ylabel("wall time of the run (s, one thread)")
    ax_cost.legend()
    path = out / "sweep.png"
    fig.savefig(path, dpi=90)

    for r in rows:
        print(
            f"run {r['run']}: h = {r['world.h']:<4g} viscosity = {r['world.viscosity']:<4g} "
            f"{r['n_fluid']:5d} particles, {r['steps']} steps, front x = {r['front_x']:.2f} m, "
            f"largest density error {r['max_density_error']:.2%}, {r['wall_s']:.1f} s"
        )
    return {
        "picture": str(path),
        "table": str(table),
        "runs": float(len(rows)),
        "front_min": min(r["front_x"] for r in rows),
        "front_max": max(r["front_x"] for r in rows),
        "max_density_error": max(r["max_density_error"] for r in rows),
    }


if __name__ == "__main__":
    main()
