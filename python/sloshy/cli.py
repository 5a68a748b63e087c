"""The ``sloshy`` command.

sloshy run dam-break                      # the default scene: 10 s, frames, then a GIF
sloshy run my_scene.toml --until 2 --every 50 --out runs/mine --format npz
sloshy run --resume runs/dam-break/checkpoint.npz --until 20
sloshy render runs/dam-break --color pressure
sloshy sweep sweep.toml                   # --resume: run only what the table lacks
sloshy dataset sweep.toml --out data/     # a LagrangeBench data set from a sweep file
sloshy scenes                             # the built-in scenes; `sloshy scenes obstacle`
sloshy info                               # prints one to start a scene file from
sloshy summary --time 1                   # the default scene without output, and a summary
sloshy --version

``python -m sloshy`` is the same command line.
"""

from __future__ import annotations

import argparse
import csv
import io as textio
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

from . import DivergenceError, SphWorld, __version__, io, scenes
from .progress import Progress

#: What `sloshy run` records in its output folder for `--resume`: scene, format, every, until
#: (and the scene's probes).
RUN_INFO = "run.json"
#: The probe samples of a run whose scene has [[probe]] entries.
PROBES_CSV = "probes.csv"
#: The columns of each probe field in probes.csv.
_PROBE_COLUMNS = {
    "pressure": ["pressure"],
    "velocity": ["velocity_x", "velocity_y"],
    "density": ["density"],
}


class _ProbeCsv:
    """probes.csv: one row per probe point per written frame, with columns time, step, probe
    (its name), index (of the point in the probe), x, y, then pressure, velocity_x, velocity_y,
    density (those that some probe samples). A cell is empty where its probe does not sample
    that field, and "nan" where the point has no fluid particle within the support radius.
    Numbers are written to round-trip (repr). Each frame's rows are written at once and
    flushed, so an interrupted run keeps every complete frame. A new run replaces the file;
    a resumed one continues it, dropping rows later than the step it resumes from."""

    def __init__(self, out: Path, probes: list[dict], append: bool, after_step: int):
        self.path = out / PROBES_CSV
        self.probes = probes
        wanted = {f for p in probes for f in p["fields"]}
        self.fields = [f for f in scenes.PROBE_FIELDS if f in wanted]
        header = ["time", "step", "probe", "index", "x", "y"]
        self.columns = header + [c for f in self.fields for c in _PROBE_COLUMNS[f]]
        #: the step of the last frame in the file, or None
        self.last_step: int | None = None
        kept: list[list[str]] = []
        if append and self.path.exists():
            text = self.path.read_text()
            text = text[: text.rfind("\n") + 1]  # a line cut off by a crash is dropped
            rows = list(csv.reader(textio.StringIO(text)))
            if rows and rows[0] == self.columns:
                for r in rows[1:]:
                    if len(r) == len(self.columns) and r[1].isdigit() and int(r[1]) <= after_step:
                        kept.append(r)
            self.last_step = int(kept[-1][1]) if kept else None
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows([self.columns, *kept])
        os.replace(tmp, self.path)
        self.file = open(self.path, "a", newline="")  # closed by close()

    def write(self, world: SphWorld) -> None:
        """The rows of every probe for the world's current state, written and flushed."""
        buf = textio.StringIO()
        w = csv.writer(buf)
        stamp = [repr(float(world.time)), str(world.steps)]
        for probe in self.probes:
            sampled = world.sample(probe["points"], probe["fields"])
            values = {k: v.tolist() for k, v in sampled.items()}
            for k, (x, y) in enumerate(probe["points"]):
                row = [*stamp, probe["name"], str(k), repr(float(x)), repr(float(y))]
                for f in self.fields:
                    if f not in values:
                        row += [""] * len(_PROBE_COLUMNS[f])
                    elif f == "velocity":
                        row += [repr(c) for c in values[f][k]]
                    else:
                        row.append(repr(values[f][k]))
                w.writerow(row)
        self.file.write(buf.getvalue())
        self.file.flush()
        self.last_step = world.steps

    def close(self) -> None:
        self.file.close()


def _probe_csv(out: Path, info: dict, append: bool, world: SphWorld) -> _ProbeCsv | None:
    """The probes.csv writer of a run with probes; None without (a new run then removes the
    probes.csv of an earlier run in the folder, as it replaces its frames)."""
    probes = info.get("probes")
    if not probes:
        if not append:
            (out / PROBES_CSV).unlink(missing_ok=True)
        return None
    return _ProbeCsv(out, probes, append, world.steps)


def _probe_info(run: dict) -> dict:
    """The scene's probes and changes, for run.json (so that --resume samples and applies
    them too)."""
    return {key: run[key] for key in ("probes", "changes") if run.get(key)}


#: What `sloshy run` renders into its output folder; a new run removes them first, so that an
#: animation never shows another run's frames.
RENDERED = ("animation.gif", "last_frame.png")


def _positive(kind: type):
    """An argparse type: a number of `kind` (int or float) > 0, else a message naming it."""

    def parse(text: str):
        what = "a whole number" if kind is int else "a number"
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what} > 0, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be {what} > 0, got {text}")
        return value

    parse.__name__ = f"positive {kind.__name__}"
    return parse


POSITIVE_INT, POSITIVE_FLOAT = _positive(int), _positive(float)


def _run_line(world: SphWorld, t_end: float, start: float, steps_run: int) -> str:
    """The detail of a run's progress line: time, steps, rate, dt."""
    wall = time.perf_counter() - start
    rate = steps_run / wall if wall > 0 else 0.0
    return (
        f"t = {world.time:.4g} / {t_end:.4g}  steps {world.steps}  {rate:,.0f} steps/s  "
        f"dt {world.last_dt:.3g}"
    )


def _load_scene(args) -> tuple[SphWorld, dict, str]:
    overrides = {}
    if args.precision is not None:
        overrides["precision"] = args.precision
    if args.threads is not None:
        overrides["threads"] = args.threads
    if args.resume:
        if overrides:
            raise scenes.SceneError("--precision/--threads cannot change a resumed world")
        if args.scene is not None:
            raise scenes.SceneError(
                f"--resume continues the scene saved in its checkpoint; leave out the scene "
                f"({args.scene!r}), or leave out --resume to start {args.scene!r} afresh"
            )
        if not Path(args.resume).is_file():
            raise scenes.SceneError(f"--resume: no checkpoint at {args.resume}")
        try:
            world = SphWorld.load(args.resume)
        except ValueError as e:
            raise scenes.SceneError(f"--resume: {e}") from None
        # the run's own options (format, frame interval, end time), as `sloshy run` left them
        info = Path(args.resume).parent / RUN_INFO
        try:
            run = json.loads(info.read_text()) if info.exists() else {}
        except ValueError as e:  # a damaged record of the run's options
            raise scenes.SceneError(f"{info}: not readable ({e}); remove it to resume") from None
        return world, run, run.pop("scene", Path(args.resume).parent.name)
    scene = args.scene if args.scene is not None else "dam-break"
    path = scenes.resolve(scene)
    if path is None:
        builder, run, _ = scenes.BUILTIN[scene]
        return builder(**overrides), dict(run), scene
    spec, text = scenes.read_toml(path)
    if isinstance(spec.get("world", {}), dict):
        spec.setdefault("world", {}).update(overrides)
    world, run = scenes.build(spec, text, str(path))
    return world, run, path.stem


def _finish(
    args, world, writer, out, fmt, start, steps0, t_end, status, reason, probes=None
) -> int:
    """The summary, checkpoint and animation of a run (fixed or adaptive dt)."""
    steps_run = world.steps - steps0
    checkpoint = world.save(out / "checkpoint.npz")
    wall = time.perf_counter() - start
    summary = [
        f"{reason}",
        f"simulated time {world.time:.4g} in {world.steps} steps, wall time {wall:.3g} s "
        f"({world.n_fluid * steps_run / max(wall, 1e-9) / 1e6:.2f} M particle-steps/s)",
        f"frames          {writer.count} written, {len(writer.frames)} in {out}"
        + (" (series.pvd for ParaView)" if fmt == "vtk" else ""),
        f"checkpoint      {checkpoint} (sloshy run --resume {checkpoint} --until T)",
        f"max density error {100 * world.max_density_error():.2f} %",
    ]
    if probes is not None:
        n = sum(len(p["points"]) for p in probes.probes)
        summary.insert(
            3, f"probes          {probes.path} ({len(probes.probes)} probes, {n} points)"
        )
    if world.emitters() or world.outlets() or world.outside == "remove":
        summary.insert(
            3,
            f"open boundaries {world.n_fluid} fluid now, {world.emitted} emitted, "
            f"{world.removed} removed",
        )
    if status == 0 and not args.no_render and len(writer.frames) > 1:
        from .render import render

        anim, png = render(out, color=args.color)
        summary.append(f"animation       {anim} (last frame: {png})")
    print("\n".join(summary))
    return status


def _drive(args, world, name, out, fmt, info, t_end, on_cadence, advance, finished) -> int:
    """The frame loop of `sloshy run`: records the run's options (run.json), writes the
    current state unless already there or off the cadence, then a frame after each advance()
    until finished(); Ctrl-C and a divergence end it with the output complete so far."""
    writer = io.writer(out, fmt, append=bool(args.resume), after=world.time)
    probes = _probe_csv(out, info, bool(args.resume), world)
    for stale in RENDERED:  # an earlier run's animation, which these frames replace
        (out / stale).unlink(missing_ok=True)
    (out / RUN_INFO).write_text(json.dumps({"scene": name, "format": fmt, **info}) + "\n")
    start = time.perf_counter()
    status, reason = 0, "done"
    steps0 = world.steps
    # the ETA counts this run's progress only (a resumed run starts part-way)
    bar = Progress(t_end, done=world.time)
    try:
        last = writer.last
        if last is None or (last[1] != world.steps and on_cadence):
            writer.write(world)
        # the same rule for the probes (their file may lag the frames by one after a crash)
        if probes is not None and (
            probes.last_step is None or (probes.last_step != world.steps and on_cadence)
        ):
            probes.write(world)
        while not finished():
            advance()
            writer.write(world)
            if probes is not None:
                probes.write(world)
            bar.update(world.time, _run_line(world, t_end, start, world.steps - steps0))
    except KeyboardInterrupt:
        status, reason = 130, "interrupted (Ctrl-C): output is complete up to the last frame"
    except DivergenceError as e:
        status, reason = 1, f"diverged: {e}"
    finally:
        bar.update(world.time, _run_line(world, t_end, start, world.steps - steps0))
        bar.close()
        writer.close()
        if probes is not None:
            probes.close()
    return _finish(args, world, writer, out, fmt, start, steps0, t_end, status, reason, probes)


def _run_adaptive(args, world, run, name, out, fmt) -> int:
    """`sloshy run` with time_step="adaptive": steps vary, so frames are spaced in simulated
    time (at multiples of the frame time, which a resumed run keeps) and --steps / --every,
    which count steps, do not apply."""
    if args.steps is not None or args.every is not None:
        print(
            "sloshy run: with time_step='adaptive' steps vary in length: give --until and "
            "--frame-time (simulated time between frames) instead of --steps / --every",
            file=sys.stderr,
        )
        return 2
    t_end = _end_time(args, world, run)
    if t_end is None:
        return 2
    frame_time = args.frame_time if args.frame_time is not None else run.get("frame_time")
    frame_time = float(frame_time if frame_time is not None else t_end / 100)
    print(
        f"sloshy {__version__}: {name}, {world.n_fluid} fluid and {world.n_boundary} wall "
        f"particles, {world.precision}, adaptive steps of at most {world.dt:g} "
        f"to t = {t_end:g}, a frame every {frame_time:g} -> {out} ({fmt})",
        file=sys.stderr,
    )
    eps = 1e-9 * frame_time

    changes = run.get("changes", [])

    def advance() -> None:
        to = min((math.floor(world.time / frame_time + 1e-9) + 1) * frame_time, t_end)
        scenes.advance(world, changes, until=to)

    on_grid = abs(world.time / frame_time - round(world.time / frame_time)) < 1e-9
    info = {"frame_time": frame_time, "until": t_end, **_probe_info(run)}
    return _drive(
        args, world, name, out, fmt, info, t_end, on_grid, advance,
        lambda: world.time >= t_end - eps,
    )  # fmt: skip


def _end_time(args, world: SphWorld, run: dict) -> float | None:
    """The simulated time a run goes to (--until, else the scene's or the resumed run's end
    time), or None after saying why there is nothing to run."""
    until = float(args.until if args.until is not None else run.get("until", 1.0))
    if until > world.time * (1 + 1e-12):
        return until
    if args.until is not None:
        print(
            f"sloshy run: --until {args.until:g} is not after the checkpoint's time "
            f"{world.time:g}: give a later end time",
            file=sys.stderr,
        )
    else:
        print(
            f"sloshy run: the run in this checkpoint is complete (t = {world.time:g}): give "
            "--until T or --steps N to continue it",
            file=sys.stderr,
        )
    return None


def cmd_run(args) -> int:
    try:
        world, run, name = _load_scene(args)
    except (scenes.SceneError, OSError) as e:
        print(f"sloshy run: {e}", file=sys.stderr)
        return 2
    out = Path(args.out or (Path(args.resume).parent if args.resume else Path("runs") / name))
    fmt = args.format or run.get("format", "vtk")
    if args.resume and args.format and run.get("format", args.format) != args.format:
        print(
            f"sloshy run: this run writes {run['format']} frames; --format cannot change on "
            "--resume (use --out for a new folder)",
            file=sys.stderr,
        )
        return 2
    if fmt not in io.FORMATS:
        print(f"sloshy run: format must be one of {', '.join(io.FORMATS)}", file=sys.stderr)
        return 2
    if world.time_step == "adaptive":
        return _run_adaptive(args, world, run, name, out, fmt)
    if args.frame_time is not None:
        print(
            "sloshy run: --frame-time is for time_step='adaptive'; a fixed dt takes --every",
            file=sys.stderr,
        )
        return 2
    # --steps or --until, else the scene's [run] steps or until; a resumed run goes on to
    # the end time of the run it continues
    steps = args.steps if args.steps is not None else None
    if steps is None and args.until is None:
        steps = run.get("steps")
    if steps is not None:
        end_step = world.steps + int(steps)
    else:
        until = _end_time(args, world, run)
        if until is None:
            return 2
        end_step = world.steps + max(0, round((until - world.time) / world.dt))
    total = end_step - world.steps
    t_end = world.time + total * world.dt
    every = args.every if args.every is not None else run.get("every")
    every = int(every if every is not None else max(1, round(total / 100)))
    print(
        f"sloshy {__version__}: {name}, {world.n_fluid} fluid and {world.n_boundary} wall "
        f"particles, {world.precision}, {total} steps of {world.dt:g} to t = {t_end:g}, "
        f"a frame every {every} steps -> {out} ({fmt})",
        file=sys.stderr,
    )

    # a resumed run continues the series there (dropping frames after the checkpoint)
    changes = run.get("changes", [])

    def advance() -> None:
        # frames at multiples of `every` steps (so a resumed run keeps the cadence) and at the
        # end
        n = min((world.steps // every + 1) * every, end_step) - world.steps
        scenes.advance(world, changes, steps=n)

    info = {"every": every, "until": t_end, **_probe_info(run)}
    return _drive(
        args, world, name, out, fmt, info, t_end, world.steps % every == 0, advance,
        lambda: world.steps >= end_step,
    )  # fmt: skip


def cmd_render(args) -> int:
    from .render import render

    try:
        anim, png = render(args.dir, color=args.color, path=args.output, fps=args.fps)
    except (FileNotFoundError, ValueError, RuntimeError) as e:
        print(f"sloshy render: {e}", file=sys.stderr)
        return 2
    print(f"{anim}\n{png}")
    return 0


def cmd_sweep(args) -> int:
    from .sweep import SweepInterrupted, run_sweep

    try:
        rows, table = run_sweep(
            args.file,
            out=args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
        )
    except scenes.SceneError as e:
        print(f"sloshy sweep: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"sloshy sweep: {e.name} is missing: pip install 'sloshy[sweep]'", file=sys.stderr)
        return 2
    except SweepInterrupted as e:
        print(
            f"\nsloshy sweep: interrupted; {e.done} of {e.total} runs are recorded in "
            f"{e.journal}; `sloshy sweep {args.file} --resume` runs the rest",
            file=sys.stderr,
        )
        return 130
    failed = [r for r in rows if r["status"] != "ok"]
    params = sorted({k for r in rows for k in r if "." in k})
    cols = ["run", *params, "status", "steps", "n_fluid", "kinetic_energy", "wall_s"]
    print("  ".join(f"{c:>14s}" for c in cols))
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c)
            v = "" if v is None else v
            cells.append(f"{v:>14.6g}" if isinstance(v, float) else f"{v!s:>14s}")
        print("  ".join(cells))
    print(f"{len(rows)} runs, {len(failed)} failed -> {table}")
    for r in failed:
        print(f"  run {r['run']}: {r['status']}: {r['error']}")
    if any(r["status"] == "lost" for r in rows):
        print(f"  (lost runs: `sloshy sweep {args.file} --resume` runs them again)")
    return 1 if failed else 0


def cmd_dataset(args) -> int:
    from .dataset import make_dataset
    from .sweep import SweepInterrupted

    try:
        out, meta, rows = make_dataset(
            args.file, out=args.out, scheduler=args.scheduler, workers=args.workers
        )
    except scenes.SceneError as e:
        print(f"sloshy dataset: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"sloshy dataset: {e.name} is missing: pip install 'sloshy[all]'", file=sys.stderr)
        return 2
    except SweepInterrupted as e:
        print(f"\nsloshy dataset: interrupted; {e.journal} is as it was", file=sys.stderr)
        return 130
    except RuntimeError as e:
        print(f"sloshy dataset: {e}", file=sys.stderr)
        return 1
    for s in ("train", "valid", "test"):
        n = meta[f"num_trajs_{s}"]
        if n:
            frames = meta["sequence_length_train"] + 1
            noun = "trajectory" if n == 1 else "trajectories"
            print(f"{out / (s + '.h5')}: {n} {noun} of {frames} frames")
    print(
        f"{out / 'metadata.json'}: dt {meta['dt']:g} x write_every {meta['write_every']}, "
        f"up to {meta['num_particles_max']} particles, connectivity radius "
        f"{meta['default_connectivity_radius']:g}"
    )
    print(f"{out / 'runs.csv'}: {len(rows)} runs and their splits")
    return 0


def cmd_tradeoff(args) -> int:
    from . import tradeoff

    if args.list:
        print("settings:")
        for name, (over, desc) in tradeoff.SETTINGS.items():
            print(f"  {name:24s} {desc}  {over}")
        print("cases (default grid marked *):")
        from .validation import CASES

        for name, (_, coarse, fine) in CASES.items():
            mark = "*" if name in tradeoff.CASES else " "
            print(f" {mark}{name:24s} resolutions {coarse} (coarse), {fine} (fine)")
        return 0
    split = lambda v: [x for x in v.split(",") if x] if v else None  # noqa: E731
    try:
        rows = tradeoff.run(
            args.out,
            cases=split(args.cases),
            settings=split(args.settings),
            resolutions=split(args.resolutions) or tradeoff.RESOLUTIONS,
            fresh=args.fresh,
        )
    except ValueError as e:
        print(f"sloshy tradeoff: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"\nsloshy tradeoff: interrupted; finished runs are in {args.out}/results.jsonl, "
            "the same command continues from there",
            file=sys.stderr,
        )
        return 130
    out = Path(args.out)
    failed = [r for r in rows if r["status"] == "failed"]
    refused = [r for r in rows if r["status"] == "refused"]
    print((out / "table.md").read_text())
    print(
        f"{len(rows)} runs, {len(failed)} failed, {len(refused)} refused up front -> "
        f"{out}/table.md, table.csv, pareto.png"
    )
    return 0


def cmd_scenes(args) -> int:
    if args.name is None:
        for name, about in scenes.describe_scenes().items():
            print(f"{name:12s} {about}")
        return 0
    files = scenes.scene_files()
    if args.name in files:
        print(files[args.name].read_text(), end="")
        return 0
    if args.name in scenes.BUILTIN:
        func = args.name.replace("-", "_")
        func = {"hydrostatic": "hydrostatic_tank", "sloshing": "sloshing_tank"}.get(func, func)
        print(
            f"{args.name} is built in Python: help(sloshy.scenes.{func}); "
            f"`sloshy scenes {next(iter(files), '')}` prints a scene file to start from"
        )
        return 0
    print(f"sloshy scenes: no built-in scene {args.name!r}", file=sys.stderr)
    return 2


def cmd_info(args) -> int:
    import importlib.util

    import numpy as np

    threads = os.environ.get("RAYON_NUM_THREADS") or str(os.cpu_count())
    print(f"sloshy       {__version__}")
    print(f"python       {platform.python_version()} ({platform.machine()}, {platform.system()})")
    print(f"numpy        {np.__version__}")
    print(f"threads      {threads} by default (RAYON_NUM_THREADS, or SphWorld(threads=N))")
    print("precision    f64 and f32 (SphWorld(precision=...))")
    print(f"scenes       {', '.join(scenes.describe_scenes())}, or a TOML scene file")
    for mod, what, extra in [
        ("matplotlib", "render, plot, validation plots", "sloshy"),
        ("meshio", "VTK output", "sloshy"),
        ("h5py", "HDF5 output", "'sloshy[io]'"),
        ("dask", "sweep", "'sloshy[sweep]'"),
        ("pyarrow", "Parquet sweep tables", "'sloshy[sweep]'"),
    ]:
        ok = importlib.util.find_spec(mod) is not None
        print(f"{mod:12s} {'yes' if ok else f'no (pip install {extra})'}: {what}")
    return 0


def cmd_summary(args) -> int:
    """Runs the default dam break without writing anything and prints a summary."""
    import numpy as np

    world = scenes.dam_break(
        wall_layers=args.wall_layers, precision=args.precision, threads=args.threads
    )
    steps = round(args.time / world.dt)
    print(f"sloshy {__version__}: dam break, 48 x 32 tank, 16 x 16 fluid block, {args.precision}")
    print(f"particles      {world.n_fluid} fluid, {world.n_boundary} boundary")
    start = time.perf_counter()
    status = 0
    try:
        world.step(steps)
    except DivergenceError as e:
        print(f"diverged       {e}")
        status = 1
    wall = time.perf_counter() - start
    x = world.positions
    x0, y0, x1, y1 = world.domain
    inside = int(np.sum((x[:, 0] >= x0) & (x[:, 0] <= x1) & (x[:, 1] >= y0) & (x[:, 1] <= y1)))
    rate = world.n_fluid * world.steps / wall / 1e6 if wall > 0 else float("nan")
    print(f"steps          {world.steps} of dt = {world.dt:g}")
    print(f"simulated time {world.time:.4g} s")
    print(f"wall time      {wall:.2f} s ({rate:.2f} M fluid particle-steps/s)")
    print(f"max density error {100 * world.max_density_error():.3f} % (compression)")
    print(f"inside tank    {inside} of {world.n_fluid} fluid particles")
    return status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="sloshy",
        description="2D SPH fluid simulation (also `python -m sloshy`).",
    )
    ap.add_argument("--version", action="version", version=f"sloshy {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene, write frames, render an animation")
    r.add_argument(
        "scene",
        nargs="?",
        default=None,
        help=f"a built-in scene ({', '.join(scenes.describe_scenes())}) or a TOML file "
        "(default dam-break; none with --resume, which continues the checkpoint's scene)",
    )
    g = r.add_mutually_exclusive_group()
    g.add_argument("--until", type=POSITIVE_FLOAT, help="simulated end time")
    g.add_argument("--steps", type=POSITIVE_INT, help="number of steps")
    r.add_argument("--every", type=POSITIVE_INT, help="steps between frames (default: ~100 frames)")
    r.add_argument(
        "--frame-time",
        type=POSITIVE_FLOAT,
        help="simulated time between frames, for time_step='adaptive' (default: until / 100)",
    )
    r.add_argument("--out", help="output folder (default runs/<scene>)")
    r.add_argument("--format", choices=io.FORMATS, help="frame format (default vtk)")
    r.add_argument("--precision", choices=["f64", "f32"])
    r.add_argument("--threads", type=POSITIVE_INT, help="worker threads (default: all cores)")
    r.add_argument("--resume", help="continue from a checkpoint.npz")
    r.add_argument("--color", default="speed", choices=["speed", "pressure", "density"])
    r.add_argument("--no-render", action="store_true", help="do not render an animation")
    r.set_defaults(func=cmd_run)

    d = sub.add_parser("render", help="render the frames of a run to a GIF/MP4 and a PNG")
    d.add_argument("dir")
    d.add_argument("--color", default="speed", choices=["speed", "pressure", "density"])
    d.add_argument("--output", help="animation path, .gif (default) or .mp4 (needs sloshy[io])")
    d.add_argument("--fps", type=POSITIVE_INT, default=20)
    d.set_defaults(func=cmd_render)

    s = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    s.add_argument("file")
    s.add_argument("--out", help="table path (.csv or .parquet)")
    s.add_argument("--scheduler", help="address of a Dask scheduler (default: a local cluster)")
    s.add_argument("--workers", type=POSITIVE_INT, help="local cluster size")
    s.add_argument(
        "--resume",
        action="store_true",
        help="run only the runs that the table does not record yet (matched by their "
        "parameters), and keep the rest",
    )
    s.set_defaults(func=cmd_sweep)

    ds = sub.add_parser(
        "dataset",
        help="run a sweep file's runs on Dask into a LagrangeBench data set "
        "(train/valid/test.h5, metadata.json)",
        description="Run the runs of a sweep file with a [dataset] section (splits = {train = "
        "0.8, valid = 0.1, test = 0.1}, every = K) on Dask and write DIR/train.h5, valid.h5, "
        "test.h5, metadata.json (LagrangeBench's layout) and runs.csv.",
    )
    ds.add_argument("file")
    ds.add_argument("--out", help="the data set's folder (default: [dataset] out)")
    ds.add_argument("--scheduler", help="address of a Dask scheduler (default: a local cluster)")
    ds.add_argument("--workers", type=POSITIVE_INT, help="local cluster size")
    ds.set_defaults(func=cmd_dataset)

    c = sub.add_parser("scenes", help="list the built-in scenes, or print one's scene file")
    c.add_argument("name", nargs="?")
    c.set_defaults(func=cmd_scenes)

    t = sub.add_parser(
        "tradeoff",
        help="measure the speed/accuracy trade: settings x validation cases -> table, plot",
    )
    t.add_argument("--out", default="runs/tradeoff", help="output folder (default runs/tradeoff)")
    t.add_argument("--cases", help="comma-separated case names (default: the default grid)")
    t.add_argument("--settings", help="comma-separated setting names (default: all)")
    t.add_argument("--resolutions", help="coarse, fine or coarse,fine (default)")
    t.add_argument("--fresh", action="store_true", help="discard cached results and rerun")
    t.add_argument("--list", action="store_true", help="list the settings and cases")
    t.set_defaults(func=cmd_tradeoff)

    i = sub.add_parser("info", help="versions, threads, precision support")
    i.set_defaults(func=cmd_info)

    m = sub.add_parser(
        "summary",
        help="run the default dam break without writing output and print a summary",
        description="Run the default dam break (a 16 x 16 block of fluid in a 48 x 32 tank) "
        "without writing output, and print particles, steps, wall time, speed, the density "
        "error and how many particles stayed in the tank.",
    )
    m.add_argument("--time", type=POSITIVE_FLOAT, default=10.0, help="simulated seconds (10)")
    m.add_argument("--precision", choices=["f64", "f32"], default="f64")
    m.add_argument("--threads", type=POSITIVE_INT, help="worker threads (default: all cores)")
    m.add_argument(
        "--wall-layers", type=POSITIVE_INT, help="wall particle layers (default: cover 2h)"
    )
    m.set_defaults(func=cmd_summary)

    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
