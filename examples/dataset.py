"""Data set: dam breaks of twelve column sizes, stored for a learned simulator.

A sweep file with a [dataset] section (what `sloshy dataset FILE --out DIR` runs) varies the
built-in dam break's column, 8 to 20 m wide and 12 to 20 m high in the 48 x 32 tank, and
`sloshy.dataset.make_dataset` runs the twelve runs on an embedded Dask cluster (two workers,
as threads) and stores each one's particle positions every 40 steps (0.02 s) in the layout of
LagrangeBench: train.h5, valid.h5 and test.h5 with one group per trajectory (`position`
[T, N, 2] float32, fluid first, then walls; `particle_type` [N], 0 fluid, 1 wall), and
metadata.json with the time step, the stride, the connectivity radius and the velocity and
acceleration statistics a model normalises its inputs by (per stored frame, not per second).
The runs go to the splits by their parameters: half train, a quarter each valid and test.
The script reads the data set back with h5py: the picture shows one trajectory's frames
coloured by particle type, every trajectory's RMS fluid speed, and the fluid's velocities
normalised by the metadata's statistics.

    python examples/dataset.py                   # 12 runs of 2 s, writes dataset.png, dataset/
    python examples/dataset.py --quick           # 4 runs of 60 steps (what the tests run)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sloshy.dataset import SPLITS, make_dataset

SWEEP = """\
[sweep]
scene = "dam-break"           # the built-in scene: h = dx = 0.5, dt = 5e-4 s
until = {until!s:<18}# simulated seconds per run

[grid]                        # every combination of these
"world.fluid_width" = {widths}
"world.fluid_height" = {heights}

[dataset]
splits = {{train = 0.5, valid = 0.25, test = 0.25}}   # shares of the runs
every = {every!s:<19}# steps between stored frames
out = "dataset"               # the folder, beside this file
"""
# LagrangeBench's particle types (metadata's NodeType): label and colour
TYPES = {0: ("fluid", "C0"), 1: ("wall", "0.55"), 2: ("moving wall", "C3")}


def draw_types(ax, position: np.ndarray, ptype: np.ndarray, dx: float) -> None:
    """One stored frame on `ax` (its limits set and the figure laid out): every particle as a
    square about dx wide, coloured by its type."""
    ax.apply_aspect()
    points_per_m = ax.get_window_extent().width / np.ptp(ax.get_xlim()) * 72.0 / ax.figure.dpi
    size = (1.5 * dx * points_per_m) ** 2  # wider than dx: no seams between pixels
    for kind, (label, colour) in TYPES.items():
        mine = ptype == kind
        if mine.any():
            ax.scatter(*position[mine].T, s=size, c=colour, marker="s", lw=0, label=label)


def main(argv: list[str] | None = None) -> dict[str, float | str]:
    ap = argparse.ArgumentParser(description="Data set: a sweep stored for a learned simulator.")
    ap.add_argument("--quick", action="store_true", help="4 runs of 60 steps")
    ap.add_argument("--out", default=".", help="folder for dataset.png, dataset/ (default: here)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.quick:
        size = {"until": 0.03, "every": 20, "widths": [12, 16], "heights": [12, 16]}
    else:
        size = {"until": 2.0, "every": 40, "widths": [8, 12, 16, 20], "heights": [12, 16, 20]}
    sweep_file = out / "dataset.toml"
    sweep_file.write_text(SWEEP.format(**size))

    folder, _, rows = make_dataset(
        sweep_file, workers=1 if args.quick else 2, processes=False, progress=False
    )

    # read it back as a learned simulator's loader would: the files and metadata.json alone
    meta = json.loads((folder / "metadata.json").read_text())
    trajectories = {}  # (split, key) -> (position, particle_type)
    for split in SPLITS:
        with h5py.File(folder / f"{split}.h5", "r") as f:
            for key in sorted(f):
                trajectories[split, key] = f[key]["position"][:], f[key]["particle_type"][:]
    per_frame_s = meta["dt"] * meta["write_every"]  # seconds between stored frames
    vel_mean, vel_std = np.array(meta["vel_mean"]), np.array(meta["vel_std"])

    fig = Figure(figsize=(12, 7), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 4, height_ratios=[1, 1.3])
    # the default 16 x 16 column: which split it went to is the parameters' hash
    shown = next(r for r in rows if (r["world.fluid_width"], r["world.fluid_height"]) == (16, 16))
    position, ptype = trajectories[shown["split"], shown["trajectory"]]
    T = len(position)
    frames = np.linspace(0, T - 1, 4).round().astype(int)
    panels = [fig.add_subplot(grid[0, i]) for i in range(len(frames))]
    for ax, t in zip(panels, frames, strict=True):
        ax.set(xlim=meta["bounds"][0], ylim=meta["bounds"][1], aspect="equal")
        where = f"{shown['split']}.h5/{shown['trajectory']}"
        ax.set_title(f"{where}: frame {t}\n(t = {t * per_frame_s:.2f} s)", fontsize="medium")
    ax_speed = fig.add_subplot(grid[1, :2])
    normalised = []  # the fluid's velocities as a model sees them
    for (split, key), (pos, types) in trajectories.items():
        x = pos[:, types == 0].astype(np.float64)
        vel = x[1:] - x[:-1]  # per frame, as LagrangeBench's statistics
        normalised.append(((vel - vel_mean) / vel_std).reshape(-1, 2))
        rms = np.sqrt((vel**2).sum(axis=2).mean(axis=1)) / per_frame_s
        colour = f"C{SPLITS.index(split)}"
        label = split if key == "00000" else None
        ax_speed.plot(np.arange(1, T) * per_frame_s, rms, color=colour, lw=1, label=label)
    ax_speed.set_xlabel("time (s)")
    ax_speed.set_ylabel("RMS fluid speed (m/s), one line a trajectory")
    ax_speed.legend(title="split")
    ax_hist = fig.add_subplot(grid[1, 2:])
    v = np.concatenate(normalised)
    edges = np.linspace(-5, 5, 81)
    for axis, name in enumerate("xy"):
        ax_hist.hist(v[:, axis], edges, histtype="step", lw=1.5, density=True, label=f"v_{name}")
    ax_hist.set_yscale("log")
    ax_hist.set_xlabel("(v - vel_mean) / vel_std, the fluid's velocities per frame, normalised")
    ax_hist.set_ylabel("density (every split)")
    ax_hist.legend()
    fig.draw_without_rendering()  # the layout first: the particles' size is the panels'
    for ax, t in zip(panels, frames, strict=True):
        draw_types(ax, position[t], ptype, meta["dx"])
    panels[0].legend(loc="upper right", fontsize="small", markerscale=3)
    path = out / "dataset.png"
    fig.savefig(path, dpi=90)

    print(f"{sweep_file}: {len(rows)} runs of scene {meta['case']} ({meta['solver']})")
    for split in SPLITS:
        mine = [p for (s, _), (p, _) in trajectories.items() if s == split]
        n = sorted({p.shape[1] for p in mine})
        file = folder / f"{split}.h5"
        print(
            f"{file}: {len(mine)} trajector{'y' if len(mine) == 1 else 'ies'}, "
            f"T = {mine[0].shape[0]} frames, N = {n[0]}{f' to {n[-1]}' if len(n) > 1 else ''} "
            f"particles, {file.stat().st_size / 1e3:.0f} kB"
        )
    print(f"{folder / 'runs.csv'}: each trajectory's run, parameters and split")
    print(f"{folder / 'metadata.json'}:")
    for key in ("dt", "write_every", "dx", "default_connectivity_radius", "bounds",
                "sequence_length_train", "num_particles_max"):  # fmt: skip
        print(f"  {key} = {meta[key]}")
    for key, unit in [("vel_mean", ""), ("vel_std", ""), ("acc_mean", "^2"), ("acc_std", "^2")]:
        print(f"  {key} = [{', '.join(f'{x:.3e}' for x in meta[key])}] m/frame{unit}")
    return {
        "picture": str(path),
        "dataset": str(folder),
        "runs": float(len(rows)),
        **{split: float(sum(s == split for s, _ in trajectories)) for split in SPLITS},
        "frames": float(T),
        "vel_std_x": float(vel_std[0]),
        "vel_std_y": float(vel_std[1]),
        "largest_normalised_velocity": float(np.abs(v).max()),
    }


if __name__ == "__main__":
    main()
