"""Parameter sweeps and data-set generation on Dask (``sloshy sweep SWEEP.toml``).

A sweep file names a scene (a built-in name or a scene file) and the parameters to vary:

    [sweep]
    scene = "dam-break"          # a built-in scene, or "my_scene.toml" (relative to this file)
    until = 1.0                  # simulated time per run (or steps = N)
    out = "sweep.csv"            # the table, one row per run (.csv, or .parquet with pyarrow)
    workers = 2                  # size of the embedded local cluster (default: the cores)
    frames = "data"              # optional: each run writes its frames to data/run_00000/ ...
    every = 100                  #   every this many steps (with frames)
    format = "npz"               #   as npz (default), hdf5 or vtk
    # scheduler = "tcp://host:8786"   # or run on an existing Dask cluster

    [grid]                       # every combination of these
    "world.viscosity" = [0.0, 0.08]
    "world.h" = [0.5, 0.25]

    [[runs]]                     # and these runs as given
    "world.dt" = 2.5e-4

Keys are "section.key" for scene files ("world.h", "fluid[0].size") and "world.key" for the
built-in scenes (their keyword arguments). Every run reports particles, steps, simulated and
wall time and summary numbers of its final state; a failed run gets its error in the row and
does not stop the others. With `frames`, a sweep generates a data set: one directory of
frames per run (positions, velocities, density, pressure, kind and time, see sloshy.io),
listed in the table's `frames` column.
"""

from __future__ import annotations

import copy
import csv
import itertools
import re
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

from .scenes import BUILTIN, SceneError, build, resolve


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
        if adaptive:
            world.step_until(float(config["until"]) * frame / frames)
        else:
            world.step(k)

    if config.get("frames"):
        from . import io

        frames = Path(config["frames"]) / f"run_{config['run']:05d}"
        row["frames"] = str(frames)
        every = int(config.get("every") or max(1, total // 100))
        n_frames = -(-total // every)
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


def configs(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The run configurations of a sweep file, and its [sweep] section."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: {e}") from None
    sweep = dict(doc.get("sweep", {}))
    if "scene" not in sweep:
        raise SceneError(f"{path}: [sweep] needs scene = a built-in name or a scene file")
    unknown = set(doc) - {"sweep", "grid", "runs"}
    if unknown:
        raise SceneError(f"{path}: unknown section(s) {', '.join(sorted(unknown))}")
    scene = str(sweep["scene"])
    builtin, spec = None, None
    scene_path = resolve(scene, path.parent)
    if scene_path is None:
        builtin = scene
    else:
        text = scene_path.read_text()
        try:
            spec = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"{scene_path}: {e}") from None
        build(spec, text, str(scene_path))  # validate once, up front
    from .io import FORMATS

    if sweep.get("format", "npz") not in FORMATS:
        raise SceneError(
            f"{path}: sweep.format must be one of {', '.join(FORMATS)}, got {sweep['format']!r}"
        )
    if sweep.get("every") is not None and (
        not isinstance(sweep["every"], int) or sweep["every"] < 1
    ):
        raise SceneError(f"{path}: sweep.every must be a positive integer")
    grid = doc.get("grid", {})
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise SceneError(f"{path}: grid.{k} must be a non-empty list of values")
    combos = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    if not grid:
        combos = []
    combos += [dict(r) for r in doc.get("runs", [])]
    if not combos:
        combos = [{}]
    out = []
    for i, overrides in enumerate(combos):
        if builtin is not None and any(not k.startswith("world.") for k in overrides):
            raise SceneError(f"{path}: built-in scenes take world.<argument> parameters only")
        out.append(
            {
                "run": i,
                "builtin": builtin,
                "spec": spec,
                "scene_name": str(scene),
                "overrides": overrides,
                "until": sweep.get("until", 1.0),
                "steps": sweep.get("steps"),
                "frames": str((path.parent / sweep["frames"]).resolve())
                if sweep.get("frames")
                else None,
                "every": sweep.get("every"),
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
        for k, fut in enumerate(as_completed(futures), 1):
            row = fut.result()
            rows.append(row)
            done_ok += row["status"] == "ok"
            if progress:
                bar = "#" * (20 * k // len(cfgs))
                tty = sys.stderr.isatty()
                print(
                    ("\r" if tty else "") + f"[{bar:20s}] {k}/{len(cfgs)} runs, "
                    f"{k - done_ok} failed",
                    end="" if tty else "\n",
                    file=sys.stderr,
                    flush=True,
                )
        if progress and sys.stderr.isatty():
            print(file=sys.stderr)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["run"])
    return rows, write_table(rows, table)
