"""Parameter sweeps and data-set generation on Dask (``sloshy sweep SWEEP.toml``).

A sweep file names a scene (a built-in name or a scene file) and the parameters to vary:

    [sweep]
    scene = "dam-break"          # a built-in scene, or "my_scene.toml" (relative to this file)
    until = 1.0                  # simulated time per run (or steps = N; default: the scene's
                                 #   [run] until or steps, else 1.0)
    out = "sweep.csv"            # the table, one row per run (.csv, or .parquet with pyarrow)
    workers = 2                  # size of the embedded local cluster (default: the cores)
    frames = "data"              # optional: each run writes its frames to data/run_00000/ ...
    every = 100                  #   every this many steps (with frames; or frame_time = T,
                                 #   simulated time, for time_step = "adaptive")
    format = "npz"               #   as npz (default), hdf5 or vtk
    # scheduler = "tcp://host:8786"   # or run on an existing Dask cluster

    [grid]                       # every combination of these
    "world.viscosity" = [0.0, 0.08]
    "world.h" = [0.5, 0.25]

    [[runs]]                     # and these runs as given
    "world.dt" = 2.5e-4

Keys are "section.key" for scene files ("world.h", "fluid[0].size") and "world.key" for the
built-in scenes (their keyword arguments). Every key of the sweep file is checked before any
run starts: an unknown one is an error naming the file, line and the known keys. Every run
reports particles, steps, simulated and wall time and summary numbers of its final state; a
failed run gets its error in the row and does not stop the others. With `frames`, a sweep
generates a data set: one directory of frames per run (positions, velocities, density,
pressure, kind and time, see sloshy.io), listed in the table's `frames` column.
"""

from __future__ import annotations

import copy
import csv
import itertools
import math
import re
import time
from pathlib import Path
from typing import Any

from ._core import SphWorld
from .progress import Progress
from .scenes import (
    _KEYS,
    BUILTIN,
    BUILTIN_ARGS,
    SECTIONS,
    SceneError,
    _Locator,
    _world_keys,
    build,
    read_toml,
    resolve,
)

#: The keys of a sweep file's [sweep] section.
SWEEP_KEYS = {
    "scene": "a built-in scene or a scene file (relative to the sweep file)",
    "until": "simulated time of each run (default: the scene's [run], else 1.0)",
    "steps": "steps of each run, instead of until",
    "out": "the table: a .csv or .parquet path (default sweep.csv)",
    "workers": "size of the embedded local Dask cluster (default: the cores)",
    "scheduler": "address of a Dask scheduler to run on instead",
    "frames": "folder of a data set: each run writes its frames to FRAMES/run_00000/, ...",
    "every": "steps between frames",
    "frame_time": 'simulated time between frames (time_step = "adaptive")',
    "format": "frame format: npz (default), hdf5 or vtk",
}
#: Scene-file sections whose entries are tables in an array ([[fluid]]): keys need an index.
_ARRAYS = ("box", "wall", "polygon", "fluid")


def _set(spec: dict, key: str, value: Any) -> None:
    """spec[section][key] = value, or spec[section][index][key] for "section[i].key"."""
    m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?\.(\w+)", key)
    if not m:
        raise SceneError(
            f"sweep: parameter {key!r} is not of the form section.key or section[i].key"
        )
    section, index, name = m.group(1), m.group(2), m.group(3)
    if index is None:
        spec.setdefault(section, {})[name] = value
    else:
        entries = spec.setdefault(section, [])
        if isinstance(entries, dict):
            entries = spec[section] = [entries]
        if int(index) >= len(entries):
            raise SceneError(f"sweep: {key}: there is no {section}[{index}] in the scene")
        entries[int(index)][name] = value


def _execute(config: dict[str, Any], row: dict[str, Any]) -> None:
    """Builds and runs one configuration, filling `row`; raises on failure."""
    import numpy as np

    if config["builtin"] is not None:
        builder, _, _ = BUILTIN[config["builtin"]]
        kwargs = {k.split(".", 1)[1]: v for k, v in config["overrides"].items()}
        kwargs.setdefault("threads", 1)
        world = builder(**kwargs)
    else:
        spec = copy.deepcopy(config["spec"])
        for k, v in config["overrides"].items():
            _set(spec, k, v)
        spec.setdefault("world", {}).setdefault("threads", 1)
        spec.pop("run", None)  # the sweep's own until, steps and frames apply
        world, _ = build(spec, name=config["scene_name"])
    # the pre-flight checks, run here (thread-safe, unlike catching warnings) into the row
    row["warnings"] = "; ".join(code for code, _ in world.check())
    world.skip_preflight()
    adaptive = world.time_step == "adaptive" and config.get("steps") is None
    if config.get("steps") is not None:
        total = int(config["steps"])
    else:
        total = max(0, round(float(config["until"]) / world.dt))

    def advance(k: int, frame: int, frames: int) -> None:
        # fixed dt: k steps; adaptive dt: up to the frame's time (steps vary in size)
        until = float(config["until"])
        if adaptive and config.get("frame_time"):
            world.step_until(min(until, frame * config["frame_time"]))
        elif adaptive:
            world.step_until(until * frame / frames)
        else:
            world.step(k)

    if config.get("frames"):
        from . import io

        frames = Path(config["frames"]) / f"run_{config['run']:05d}"
        row["frames"] = str(frames)
        every = int(config.get("every") or max(1, total // 100))
        n_frames = -(-total // every)
        if adaptive and config.get("frame_time"):
            n_frames = max(1, math.ceil(float(config["until"]) / config["frame_time"] - 1e-9))
        with io.writer(frames, config.get("format", "npz")) as out:
            out.write(world)
            done = 0
            for frame in range(1, n_frames + 1):
                k = min(every, total - done)
                advance(k, frame, n_frames)
                done += k
                out.write(world)
    else:
        advance(total, 1, 1)
    x = world.positions
    row.update(
        {
            "status": "ok",
            "error": "",
            "n_fluid": world.n_fluid,
            "n_boundary": world.n_boundary,
            "steps": world.steps,
            "sim_time": world.time,
            "kinetic_energy": world.kinetic_energy(),
            "max_density_error": world.max_density_error(),
            "front_x": float(x[:, 0].max()) if len(x) else float("nan"),
            "mean_y": float(x[:, 1].mean()) if len(x) else float("nan"),
            "finite": bool(np.isfinite(x).all()),
        }
    )


def run_one(config: dict[str, Any]) -> dict[str, Any]:
    """Builds and runs one configuration; never raises (a failure becomes the row's error).
    The pre-flight findings go to the row's "warnings" column (their codes), not to stderr."""
    row: dict[str, Any] = {"run": config["run"], **config["overrides"], "warnings": ""}
    start = time.perf_counter()
    try:
        _execute(config, row)
    except Exception as e:  # a failed run is reported, and the others go on
        row.update({"status": "error", "error": f"{type(e).__name__}: {e}"})
    row["wall_s"] = time.perf_counter() - start
    return row


def _check_sweep(sweep: Any, where: _Locator, path: Path) -> dict[str, Any]:
    """The [sweep] section, checked: every key known, every value usable."""
    from .io import FORMATS

    if not isinstance(sweep, dict):
        raise SceneError(f"{path}: [sweep] must be a table")
    if "scene" not in sweep:
        raise SceneError(f"{path}: [sweep] needs scene = a built-in name or a scene file")
    for key, value in sweep.items():
        at = f"{where.where('sweep', None, key)}sweep.{key}"
        if key not in SWEEP_KEYS:
            raise SceneError(f"{at}: unknown key; known: {', '.join(SWEEP_KEYS)}")
        if key in ("until", "frame_time"):
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0):
                raise SceneError(f"{at}: must be a positive number (simulated time), got {value!r}")
        elif key in ("steps", "every", "workers"):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise SceneError(f"{at}: must be a whole number >= 1, got {value!r}")
        elif key == "format" and value not in FORMATS:
            raise SceneError(f"{at}: must be one of {', '.join(FORMATS)}, got {value!r}")
        elif key in ("scene", "out", "frames", "scheduler") and not isinstance(value, str):
            raise SceneError(f"{at}: must be a string, got {value!r}")
    if "until" in sweep and "steps" in sweep:
        raise SceneError(f"{where.where('sweep', None, 'steps')}sweep.steps: give until or steps")
    if not str(sweep.get("out", ".csv")).endswith((".csv", ".parquet")):
        raise SceneError(
            f"{where.where('sweep', None, 'out')}sweep.out: must end in .csv or .parquet"
        )
    return dict(sweep)


def _check_key(key: str, builtin: str | None, spec: dict | None) -> str | None:
    """What is wrong with parameter name `key` for this scene (None: nothing)."""
    m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?\.(\w+)", key)
    if not m:
        return "is not of the form section.key or section[i].key"
    section, index, name = m.group(1), m.group(2), m.group(3)
    if builtin is not None:
        known = sorted(_world_keys() | set(BUILTIN_ARGS[builtin]))
        if section != "world" or index is not None:
            return f"built-in scene {builtin} takes world.<argument> parameters only"
        if name not in known:
            return f"unknown argument of {builtin}; known: {', '.join(known)}"
        return None
    sections = [s for s in SECTIONS if s != "run"]
    if section not in sections:
        return (
            f"unknown section {section!r}; known: {', '.join(sections)} (the runs' length, "
            "frames and format are the [sweep] section's)"
        )
    known = sorted(_world_keys() if section == "world" else _KEYS[section])
    if name not in known:
        return f"unknown key {name!r} of [{section}]; known: {', '.join(known)}"
    if section in _ARRAYS:
        entries = (spec or {}).get(section, [])
        entries = [entries] if isinstance(entries, dict) else entries
        if index is None:
            return f"[[{section}]] entries are numbered: {section}[0].{name}, ..."
        if int(index) >= len(entries):
            return f"there is no {section}[{index}] in the scene ({len(entries)} entries)"
    elif index is not None:
        return f"[{section}] is one table: {section}.{name}"
    return None


def configs(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The run configurations of a sweep file, and its [sweep] section. Every key and every
    world parameter of every run is checked here, before any run starts: a mistake is one
    SceneError naming the file, line and key, not a failed row per run."""
    path = Path(path)
    doc, text = read_toml(path)
    where = _Locator(text, str(path))
    unknown = set(doc) - {"sweep", "grid", "runs"}
    if unknown:
        raise SceneError(
            f"{where.where(sorted(unknown)[0], None, None)}unknown section(s) "
            f"{', '.join(sorted(unknown))}; known: sweep, grid, runs"
        )
    sweep = _check_sweep(doc.get("sweep", {}), where, path)
    scene = sweep["scene"]
    builtin, spec = None, None
    scene_path = resolve(scene, path.parent)
    if scene_path is None:
        builtin = scene
        run = dict(BUILTIN[scene][1])
        world_params: dict[str, Any] = {}
    else:
        spec, scene_text = read_toml(scene_path)
        _, run = build(spec, scene_text, str(scene_path))  # validate once, up front
        world_params = dict(spec.get("world", {}))
    # the runs' length and frames: the sweep's, else the scene's own [run]
    if "until" in sweep or "steps" in sweep:
        run.pop("until", None)
        run.pop("steps", None)
    run |= {k: sweep[k] for k in ("until", "steps", "every", "frame_time") if k in sweep}
    grid = doc.get("grid", {})
    runs = doc.get("runs", [])
    if not isinstance(grid, dict):
        raise SceneError(f"{where.where('grid', None, None)}[grid] must be a table")
    if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
        raise SceneError(f"{where.where('runs', None, None)}runs must be tables ([[runs]])")
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise SceneError(f"{where.where('grid', None, k)}grid.{k} must be a non-empty list")
    located = [(k, where.where("grid", None, k), f"grid.{k}") for k in grid]
    located += [
        (k, where.where("runs", i, k), f"runs[{i}].{k}") for i, r in enumerate(runs) for k in r
    ]
    for key, at, label in located:
        problem = _check_key(key, builtin, spec)
        if problem is not None:
            raise SceneError(f"{at}{label}: {problem}")
    combos = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    origin = [None] * len(combos) + list(range(len(runs)))
    combos += [dict(r) for r in runs]
    if not combos:
        combos, origin = [{}], [None]
    out = []
    for i, (overrides, from_runs) in enumerate(zip(combos, origin, strict=True)):
        # the world's arguments of this run, checked without building its particles
        params = world_params | {
            k.split(".", 1)[1]: v
            for k, v in overrides.items()
            if k.startswith("world.") and k.split(".", 1)[1] not in BUILTIN_ARGS.get(scene, ())
        }
        try:
            SphWorld(**params)
        except (TypeError, ValueError) as e:
            name = str(e).split(":")[0]
            key, detail = f"world.{name}", str(e).removeprefix(f"{name}: ")
            if key not in overrides:  # a combination of arguments
                given = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
                at, label, detail = f"{path}: ", f"run {i} ({given})", str(e)
            elif from_runs is None:
                at, label = where.where("grid", None, key), f"grid.{key}"
            else:
                at, label = where.where("runs", from_runs, key), f"runs[{from_runs}].{key}"
            raise SceneError(f"{at}{label}: {detail}") from None
        out.append(
            {
                "run": i,
                "builtin": builtin,
                "spec": spec,
                "scene_name": str(scene),
                "overrides": overrides,
                "until": run.get("until", 1.0),
                "steps": run.get("steps"),
                "frames": str((path.parent / sweep["frames"]).resolve())
                if sweep.get("frames")
                else None,
                "every": run.get("every"),
                "frame_time": run.get("frame_time"),
                "format": sweep.get("format", "npz"),
            }
        )
    return out, sweep


def write_table(rows: list[dict[str, Any]], path: Path) -> Path:
    """Writes `rows` as CSV (or Parquet for a .parquet path, with pyarrow)."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        # every key in every row: runs from [[runs]] may vary parameters the grid does not
        pq.write_table(pa.Table.from_pylist([{k: r.get(k) for k in keys} for r in rows]), path)
        return path
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


def run_sweep(
    path: str | Path,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: bool = True,
) -> tuple[list[dict[str, Any]], Path]:
    """Runs a sweep file on Dask: an embedded local cluster (`workers` processes, or threads
    with processes=False), or the scheduler at `scheduler`. Returns the rows (in run order)
    and the table's path."""
    from dask.distributed import Client, LocalCluster, as_completed

    path = Path(path)
    cfgs, sweep = configs(path)
    scheduler = scheduler or sweep.get("scheduler")
    table = Path(out) if out else path.parent / sweep.get("out", "sweep.csv")
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or int(sweep.get("workers", 0)) or None
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=processes, dashboard_address=None
        )
        client = Client(cluster)
    rows: list[dict[str, Any]] = []
    try:
        futures = client.map(run_one, cfgs, pure=False)
        done_ok = 0
        bar = Progress(len(cfgs)) if progress else None
        for k, fut in enumerate(as_completed(futures), 1):
            row = fut.result()
            rows.append(row)
            done_ok += row["status"] == "ok"
            if bar is not None:
                bar.update(k, f"{k}/{len(cfgs)} runs, {k - done_ok} failed")
        if bar is not None:
            bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["run"])
    return rows, write_table(rows, table)
