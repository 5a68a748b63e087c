"""The ``sloshy`` command.

sloshy run dam-break                      # the default scene: 10 s, frames, then a GIF
sloshy run my_scene.toml --until 2 --every 50 --out runs/mine --format npz
sloshy run --resume runs/dam-break/checkpoint.npz --until 20
sloshy render runs/dam-break --color pressure
sloshy sweep sweep.toml
sloshy scenes                             # the built-in scenes; `sloshy scenes obstacle`
sloshy info                               # prints one to start a scene file from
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
    """The scene's probes, for run.json (so that --resume samples them too)."""
    return {"probes": run["probes"]} if run.get("probes") else {}


def _progress(
    world: SphWorld, t_end: float, start: float, steps_run: int, done: bool = False
) -> None:
    wall = time.perf_counter() - start
    rate = steps_run / wall if wall > 0 else 0.0
    frac = min(1.0, world.time / t_end) if t_end > 0 else 1.0
    bar = "#" * int(24 * frac)
    eta = (wall / frac - wall) if frac > 0 else float("nan")
    line = (
        f"\r[{bar:24s}] t = {world.time:.4g} / {t_end:.4g}  steps {world.steps}  "
        f"{rate:,.0f} steps/s  dt {world.last_dt:.3g}  ETA {eta:4.0f} s "
    )
    last = getattr(_progress, "last", -1.0)
    if sys.stderr.isatty():
        print(line, end="\n" if done else "", file=sys.stderr, flush=True)
    elif (done and last < frac) or (not done and int(10 * frac) != int(10 * last)):
        print(line.strip("\r"), file=sys.stderr, flush=True)
    _progress.last = frac  # type: ignore[attr-defined]


def _load_scene(args) -> tuple[SphWorld, dict, str]:
    overrides = {}
    if args.precision:
        overrides["precision"] = args.precision
    if args.threads:
        overrides["threads"] = args.threads
    if args.resume:
        if overrides:
            raise SystemExit("sloshy run: --precision/--threads cannot change a resumed world")
        if not Path(args.resume).is_file():
            raise scenes.SceneError(f"--resume: no checkpoint at {args.resume}")
        world = SphWorld.load(args.resume)
        # the run's own options (format, frame interval, end time), as `sloshy run` left them
        info = Path(args.resume).parent / RUN_INFO
        run = json.loads(info.read_text()) if info.exists() else {}
        return world, run, run.pop("scene", Path(args.resume).parent.name)
    path = scenes.resolve(args.scene)
    if path is None:
        builder, run, _ = scenes.BUILTIN[args.scene]
        return builder(**overrides), dict(run), args.scene
    import tomllib

    text = path.read_text()
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise scenes.SceneError(f"{path}: {e}") from None
    spec.setdefault("world", {}).update(overrides)
    world, run = scenes.build(spec, text, str(path))
    return world, run, path.stem


def _finish(
    args, world, writer, out, fmt, start, steps0, t_end, status, reason, probes=None
) -> int:
    """The summary, checkpoint and animation of a run (fixed or adaptive dt)."""
    steps_run = world.steps - steps0
    _progress(world, t_end, start, steps_run, done=True)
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
    (out / RUN_INFO).write_text(json.dumps({"scene": name, "format": fmt, **info}) + "\n")
    start = time.perf_counter()
    status, reason = 0, "done"
    steps0 = world.steps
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
            _progress(world, t_end, start, world.steps - steps0)
    except KeyboardInterrupt:
        status, reason = 130, "interrupted (Ctrl-C): output is complete up to the last frame"
    except DivergenceError as e:
        status, reason = 1, f"diverged: {e}"
    finally:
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
    t_end = float(args.until if args.until is not None else run.get("until", 1.0))
    frame_time = float(args.frame_time or run.get("frame_time") or t_end / 100)
    if not (frame_time > 0 and math.isfinite(frame_time)):
        print("sloshy run: --frame-time must be positive", file=sys.stderr)
        return 2
    print(
        f"sloshy {__version__}: {name}, {world.n_fluid} fluid and {world.n_boundary} wall "
        f"particles, {world.precision}, adaptive steps of at most {world.dt:g} "
        f"to t = {t_end:g}, a frame every {frame_time:g} -> {out} ({fmt})",
        file=sys.stderr,
    )
    eps = 1e-9 * frame_time

    def advance() -> None:
        world.step_until(min((math.floor(world.time / frame_time + 1e-9) + 1) * frame_time, t_end))

    on_grid = abs(world.time / frame_time - round(world.time / frame_time)) < 1e-9
    info = {"frame_time": frame_time, "until": t_end, **_probe_info(run)}
    return _drive(
        args, world, name, out, fmt, info, t_end, on_grid, advance,
        lambda: world.time >= t_end - eps,
    )  # fmt: skip


def cmd_run(args) -> int:
    try:
        world, run, name = _load_scene(args)
    except scenes.SceneError as e:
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
    if args.steps is not None:
        end_step = world.steps + args.steps
    else:
        # a resumed run goes on to --until, or to the end time of the run it continues
        until = args.until if args.until is not None else run.get("until", 1.0)
        end_step = world.steps + max(0, round((float(until) - world.time) / world.dt))
    total = end_step - world.steps
    t_end = world.time + total * world.dt
    every = int(args.every or run.get("every") or max(1, round(total / 100)))
    if every < 1:
        print("sloshy run: --every must be at least 1", file=sys.stderr)
        return 2
    print(
        f"sloshy {__version__}: {name}, {world.n_fluid} fluid and {world.n_boundary} wall "
        f"particles, {world.precision}, {total} steps of {world.dt:g} to t = {t_end:g}, "
        f"a frame every {every} steps -> {out} ({fmt})",
        file=sys.stderr,
    )

    # a resumed run continues the series there (dropping frames after the checkpoint)
    def advance() -> None:
        # frames at multiples of `every` steps (so a resumed run keeps the cadence) and at the
        # end
        world.step(min((world.steps // every + 1) * every, end_step) - world.steps)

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
    from .sweep import run_sweep

    try:
        rows, table = run_sweep(
            args.file, out=args.out, scheduler=args.scheduler, workers=args.workers
        )
    except scenes.SceneError as e:
        print(f"sloshy sweep: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"sloshy sweep: {e.name} is missing: pip install 'sloshy[sweep]'", file=sys.stderr)
        return 2
    failed = [r for r in rows if r["status"] != "ok"]
    params = [k for k in rows[0] if "." in k] if rows else []
    for k in {k for r in rows for k in r if "." in k} - set(params):
        params.append(k)
    cols = ["run", *sorted(params), "status", "steps", "n_fluid", "kinetic_energy", "wall_s"]
    print("  ".join(f"{c:>14s}" for c in cols))
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:>14.6g}" if isinstance(v, float) else f"{v!s:>14s}")
        print("  ".join(cells))
    print(f"{len(rows)} runs, {len(failed)} failed -> {table}")
    for r in failed:
        print(f"  run {r['run']}: {r['error']}")
    return 1 if failed else 0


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
    failed = [r for r in rows if r["status"] != "ok"]
    print((out / "table.md").read_text())
    print(f"{len(rows)} runs, {len(failed)} failed -> {out}/table.md, table.csv, pareto.png")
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
        func = {"hydrostatic": "hydrostatic_tank"}.get(func, func)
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sloshy", description="2D SPH fluid simulation.")
    sub = ap.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene, write frames, render an animation")
    r.add_argument(
        "scene",
        nargs="?",
        default="dam-break",
        help=f"a built-in scene ({', '.join(scenes.describe_scenes())}) or a TOML file",
    )
    g = r.add_mutually_exclusive_group()
    g.add_argument("--until", type=float, help="simulated end time")
    g.add_argument("--steps", type=int, help="number of steps")
    r.add_argument("--every", type=int, help="steps between frames (default: ~100 frames)")
    r.add_argument(
        "--frame-time",
        type=float,
        help="simulated time between frames, for time_step='adaptive' (default: until / 100)",
    )
    r.add_argument("--out", help="output folder (default runs/<scene>)")
    r.add_argument("--format", choices=io.FORMATS, help="frame format (default vtk)")
    r.add_argument("--precision", choices=["f64", "f32"])
    r.add_argument("--threads", type=int)
    r.add_argument("--resume", help="continue from a checkpoint.npz")
    r.add_argument("--color", default="speed", choices=["speed", "pressure", "density"])
    r.add_argument("--no-render", action="store_true", help="do not render an animation")
    r.set_defaults(func=cmd_run)

    d = sub.add_parser("render", help="render the frames of a run to a GIF/MP4 and a PNG")
    d.add_argument("dir")
    d.add_argument("--color", default="speed", choices=["speed", "pressure", "density"])
    d.add_argument("--output", help="animation path, .gif (default) or .mp4 (needs ffmpeg)")
    d.add_argument("--fps", type=int, default=20)
    d.set_defaults(func=cmd_render)

    s = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    s.add_argument("file")
    s.add_argument("--out", help="table path (.csv or .parquet)")
    s.add_argument("--scheduler", help="address of a Dask scheduler (default: a local cluster)")
    s.add_argument("--workers", type=int, help="local cluster size")
    s.set_defaults(func=cmd_sweep)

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

    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
