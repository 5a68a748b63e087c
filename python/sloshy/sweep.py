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

Each row is recorded as soon as its run finishes (see Journal), with a `key` column: a hash of
the run's scene, parameters, length and output. `run_sweep(..., resume=True)` (`sloshy sweep
FILE --resume`) runs only the runs whose key the table lacks, so a sweep stopped by Ctrl-C,
`kill -9` or a lost machine loses at most the runs that were in flight. A [dataset] section
is for `sloshy dataset` (sloshy.dataset).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import datetime
import hashlib
import io as textio
import itertools
import json
import math
import os
import re
import time
from collections.abc import Iterator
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
from .scenes import advance as advance_world  # (sweep.py has its own advance functions)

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


def build_world(config: dict[str, Any]) -> SphWorld:
    """The world of one run configuration (one thread unless the run sets threads)."""
    return build_run(config)[0]


def build_run(config: dict[str, Any]) -> tuple[SphWorld, list[dict[str, Any]]]:
    """The world of one run configuration and its scene's [[change]] entries (see
    scenes.advance)."""
    if config["builtin"] is not None:
        builder, _, _ = BUILTIN[config["builtin"]]
        kwargs = {k.split(".", 1)[1]: v for k, v in config["overrides"].items()}
        kwargs.setdefault("threads", 1)
        return builder(**kwargs), []
    spec = copy.deepcopy(config["spec"])
    for k, v in config["overrides"].items():
        _set(spec, k, v)
    spec.setdefault("world", {}).setdefault("threads", 1)
    spec.pop("run", None)  # the sweep's own until, steps and frames apply
    world, run = build(spec, name=config["scene_name"])
    return world, run.get("changes", [])


def _execute(config: dict[str, Any], row: dict[str, Any]) -> None:
    """Builds and runs one configuration, filling `row`; raises on failure."""
    import numpy as np

    world, changes = build_run(config)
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
            advance_world(world, changes, until=min(until, frame * config["frame_time"]))
        elif adaptive:
            advance_world(world, changes, until=until * frame / frames)
        else:
            advance_world(world, changes, steps=k)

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
    row: dict[str, Any] = {
        "run": config["run"],
        "key": config["key"],
        **config["overrides"],
        "warnings": "",
    }
    start = time.perf_counter()
    try:
        _execute(config, row)
    except Exception as e:  # a failed run is reported, and the others go on
        row.update({"status": "error", "error": f"{type(e).__name__}: {e}"})
    row["wall_s"] = time.perf_counter() - start
    row["finished"] = _now()
    return row


def _now() -> str:
    """The current time, UTC, ISO 8601 to the microsecond (a run's "finished" column)."""
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="microseconds")


def _canonical(value: Any) -> str:
    """A stable text of `value` (sorted keys, floats as repr) for hashing."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _keys(identities: list[Any]) -> list[str]:
    """A 16-hex-digit SHA-256 key of each identity; a repeated identity gets a different key
    per repeat (the k-th repeat hashes with "#k"), so every run has its own."""
    seen: dict[str, int] = {}
    out = []
    for ident in identities:
        text = _canonical(ident)
        k = seen.get(text, 0)
        seen[text] = k + 1
        out.append(hashlib.sha256(f"{text}#{k}".encode() if k else text.encode()).hexdigest()[:16])
    return out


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
    unknown = set(doc) - {"sweep", "grid", "runs", "dataset"}
    if unknown:
        raise SceneError(
            f"{where.where(sorted(unknown)[0], None, None)}unknown section(s) "
            f"{', '.join(sorted(unknown))}; known: sweep, grid, runs, dataset"
        )
    sweep = _check_sweep(doc.get("sweep", {}), where, path)
    if "dataset" in doc:  # used by `sloshy dataset`; checked here too, with everything else
        from .dataset import check_dataset

        check_dataset(doc["dataset"], where, path)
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
    # each run's key: its scene (the name, or the scene file's content), parameters, length and
    # output; what --resume matches rows by, so an edited sweep file reruns what changed
    scene_id = builtin if builtin is not None else spec
    idents = [
        {
            "scene": scene_id,
            "overrides": c["overrides"],
            "until": c["until"] if c["steps"] is None else None,
            "steps": c["steps"],
            "frames": sweep.get("frames"),
            **(
                {"every": c["every"], "frame_time": c["frame_time"], "format": c["format"]}
                if sweep.get("frames")
                else {}
            ),
        }
        for c in out
    ]
    for c, key in zip(out, _keys(idents), strict=True):
        c["key"] = key
    return out, sweep


#: The columns of a sweep's table after run, key and the parameters ("frames" only with
#: frames). status is "ok", "error" (the run failed: its error) or "lost" (its worker died or
#: the cluster failed it: --resume runs it again).
RESULT_COLUMNS = [
    "warnings", "status", "error", "n_fluid", "n_boundary", "steps", "sim_time",
    "kinetic_energy", "max_density_error", "front_x", "mean_y", "finite", "frames", "wall_s",
    "finished",
]  # fmt: skip
#: How the cells of these columns read back from a CSV table (the others stay text).
_PARSE: dict[str, Any] = {
    "run": int, "n_fluid": int, "n_boundary": int, "steps": int, "sim_time": float,
    "kinetic_energy": float, "max_density_error": float, "front_x": float, "mean_y": float,
    "finite": lambda s: s == "True", "wall_s": float,
}  # fmt: skip


def columns(cfgs: list[dict[str, Any]], frames: bool = False) -> list[str]:
    """The columns of the table of these runs: run, key, every parameter that some run sets
    (in order of first appearance), then RESULT_COLUMNS."""
    params: list[str] = []
    for c in cfgs:
        params += [k for k in c["overrides"] if k not in params]
    return ["run", "key", *params, *(c for c in RESULT_COLUMNS if frames or c != "frames")]


def _cell(column: str, text: str) -> Any:
    """The value of a CSV cell: typed for the columns in _PARSE; an empty cell is None
    (a parameter this run does not set, a result a failed run lacks), or "" in a text
    column."""
    if text == "":
        return "" if column in ("warnings", "error") else None
    return _PARSE.get(column, str)(text)


def _one_line(v: Any) -> Any:
    """A cell with no line breaks (so that a table's rows are its lines)."""
    return " ".join(v.splitlines()) if isinstance(v, str) else v


def _complete_text(path: Path) -> str:
    """The text of `path` up to its last line break: what a writer killed mid-line wrote
    whole."""
    data = path.read_bytes()
    return data[: data.rfind(b"\n") + 1].decode()


class Journal:
    """A sweep's rows as they finish, each written whole, flushed and fsync'd before the next,
    so that a sweep stopped at any point (Ctrl-C, kill -9, a lost machine) keeps every
    finished row.

    A CSV table is its own journal: rows are appended to it as runs finish, and at the end it
    is rewritten in run order. A Parquet file cannot be appended to, so a Parquet table's rows
    go to a JSON Lines file beside it, TABLE.partial.jsonl (JSON, unlike CSV, keeps each
    value's type); the Parquet table is written from it at the end and the journal removed.
    Final tables are written to a temporary file and renamed into place."""

    def __init__(self, table: Path, cols: list[str]):
        self.table = table
        self.columns = cols
        self.parquet = table.suffix == ".parquet"
        self.path = table.with_name(table.name + ".partial.jsonl") if self.parquet else table
        self._file: Any = None

    def read(self) -> list[dict[str, Any]]:
        """The rows recorded so far, oldest first (a Parquet table's, then its journal's),
        complete lines only; ValueError naming the file if one cannot be read."""
        rows: list[dict[str, Any]] = []
        if self.parquet and self.table.exists():
            import pyarrow.parquet as pq

            try:
                rows += pq.read_table(self.table).to_pylist()
            except Exception as e:
                raise ValueError(f"{self.table}: cannot be read: {e}") from None
        if not self.path.exists():
            return rows
        text = _complete_text(self.path)
        if self.parquet:
            for n, line in enumerate(text.splitlines(), 1):
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as e:
                    raise ValueError(f"{self.path}:{n}: not a row ({e})") from None
            return rows
        reader = csv.DictReader(text.splitlines())
        if reader.fieldnames is not None and not {"key", "status"} <= set(reader.fieldnames):
            raise ValueError(
                f"{self.path}: has no key and status columns (not a sweep table of this "
                "sloshy version); run without --resume to replace it"
            )
        for r in reader:
            if None in r or None in r.values():  # more or fewer cells than the header
                raise ValueError(f"{self.path}:{reader.line_num}: a row of the wrong length")
            rows.append({k: _cell(k, v) for k, v in r.items()})
        return rows

    def start(self, rows: list[dict[str, Any]]) -> None:
        """Replaces the journal with `rows` (dropping whatever a killed writer left half
        written) and opens it for appending."""
        from .io import _atomic_write

        def write(tmp):
            with open(tmp, "w", newline="") as f:
                if self.parquet:
                    f.writelines(self._line(r) for r in rows)
                else:
                    w = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
                    w.writeheader()
                    w.writerows({k: _one_line(v) for k, v in r.items()} for r in rows)

        _atomic_write(self.path, write)
        self._file = open(self.path, "a", newline="")  # closed by close()

    def _line(self, row: dict[str, Any]) -> str:
        if self.parquet:
            return json.dumps({k: row.get(k) for k in self.columns}, default=str) + "\n"
        buf = textio.StringIO()
        csv.DictWriter(buf, fieldnames=self.columns, extrasaction="ignore").writerow(
            {k: _one_line(v) for k, v in row.items()}
        )
        return buf.getvalue()

    def append(self, row: dict[str, Any]) -> None:
        """Writes one row and forces it to disk."""
        self._file.write(self._line(row))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def finish(self, rows: list[dict[str, Any]]) -> Path:
        """Closes the journal and writes the table of `rows`."""
        self.close()
        write_table(rows, self.table, self.columns)
        if self.parquet:
            self.path.unlink(missing_ok=True)
        return self.table


def write_table(rows: list[dict[str, Any]], path: Path, cols: list[str] | None = None) -> Path:
    """Writes `rows` as CSV (or Parquet for a .parquet path, with pyarrow), to a temporary
    file renamed into place; `cols` (default: every key, in order of first appearance)."""
    from .io import _atomic_write

    keys: list[str] = list(cols) if cols is not None else []
    if cols is None:
        for r in rows:
            keys += [k for k in r if k not in keys]
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        # every key in every row: runs from [[runs]] may vary parameters the grid does not
        t = pa.Table.from_pylist([{k: r.get(k) for k in keys} for r in rows])
        _atomic_write(path, lambda tmp: pq.write_table(t, tmp))
        return path

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows({k: _one_line(v) for k, v in r.items()} for r in rows)

    _atomic_write(path, write)
    return path


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep: `done` of `total` runs are recorded in `journal`."""

    def __init__(self, journal: Path, done: int, total: int):
        super().__init__(f"{done} of {total} runs recorded in {journal}")
        self.journal, self.done, self.total = journal, done, total


@contextlib.contextmanager
def dask_client(
    scheduler: str | None, workers: int | None, processes: bool = True
) -> Iterator[Any]:
    """A Dask client: of the scheduler at `scheduler`, else of an embedded LocalCluster of
    `workers` single-threaded workers (processes, or threads with processes=False; default:
    one per core). Both are closed on leaving."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address=None
        )
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _resumed(
    journal: Journal, cfgs: list[dict[str, Any]], sweep_file: Path
) -> dict[str, dict[str, Any]]:
    """The rows of the table to resume, by key, for the runs of `cfgs` they record (the last
    row of a key wins; "lost" rows are left out, to be run again). Each row's run number and
    parameters are the sweep file's. SceneError if the table has rows of other runs."""
    by_key = {c["key"]: c for c in cfgs}
    done: dict[str, dict[str, Any]] = {}
    foreign = 0
    for r in journal.read():
        c = by_key.get(str(r.get("key")))
        if c is None:
            foreign += 1
            continue
        done[c["key"]] = r | {"run": c["run"], **c["overrides"]}
    if foreign:
        raise SceneError(
            f"{journal.path}: {foreign} row(s) of runs that {sweep_file} does not have (its "
            "scene, until or steps, frames or a parameter changed?); move the table away, or "
            "run without --resume to replace it"
        )
    for key, r in done.items():
        c = by_key[key]
        expect = str(Path(c["frames"]) / f"run_{c['run']:05d}") if c["frames"] else None
        if r.get("status") == "ok" and r.get("frames") != expect:
            raise SceneError(
                f"{journal.path}: run {c['run']} wrote its frames to {r.get('frames')}, not "
                f"{expect} (the runs were renumbered: the grid or [[runs]] changed); resume "
                "with the sweep file that wrote the table, or run without --resume"
            )
    return {k: r for k, r in done.items() if r.get("status") != "lost"}


def run_sweep(
    path: str | Path,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: bool = True,
    resume: bool = False,
) -> tuple[list[dict[str, Any]], Path]:
    """Runs a sweep file on Dask: an embedded local cluster (`workers` processes, or threads
    with processes=False), or the scheduler at `scheduler`. Returns the rows (in run order)
    and the table's path.

    Each run's row is recorded as soon as it finishes (see Journal). With resume=True, the runs
    that the table already records (by their key: scene, parameters, length, output) are not
    run again, except those "lost" to a dead worker; the table ends with every run once. A
    lost worker fails only the runs it held (status "lost"); the others go on. Ctrl-C raises
    SweepInterrupted once the cluster is closed, with every finished row recorded."""
    from dask.distributed import as_completed

    path = Path(path)
    cfgs, sweep = configs(path)
    scheduler = scheduler or sweep.get("scheduler")
    table = Path(out) if out else path.parent / sweep.get("out", "sweep.csv")
    journal = Journal(table, columns(cfgs, frames=bool(sweep.get("frames"))))
    try:
        done = _resumed(journal, cfgs, path) if resume else {}
    except ValueError as e:
        raise SceneError(str(e)) from None
    if not resume and journal.parquet:
        table.unlink(missing_ok=True)  # replaced, as a CSV table is, from the start
    todo = [c for c in cfgs if c["key"] not in done]
    rows = list(done.values())
    journal.start(sorted(rows, key=lambda r: r["run"]))
    bar = None
    try:
        if todo:
            n = workers or int(sweep.get("workers", 0)) or None
            with dask_client(scheduler, n, processes) as client:
                futures = client.map(run_one, todo, pure=False)
                config_of = {f.key: c for f, c in zip(futures, todo, strict=True)}
                # the ETA counts this call's runs only (Progress: done= is not this run's work)
                bar = Progress(len(cfgs), done=len(rows)) if progress else None
                failed = sum(r.get("status") != "ok" for r in rows)
                for fut in as_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as e:  # the worker died, or the cluster gave up on it
                        c = config_of[fut.key]
                        row = {"run": c["run"], "key": c["key"], **c["overrides"]}
                        row |= {"status": "lost", "error": f"{type(e).__name__}: {e}"}
                        row["finished"] = _now()
                    journal.append(row)
                    rows.append(row)
                    failed += row["status"] != "ok"
                    if bar is not None:
                        bar.update(len(rows), f"{len(rows)}/{len(cfgs)} runs, {failed} failed")
                if bar is not None:
                    bar.close()
                    bar = None
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        journal.close()
        raise SweepInterrupted(journal.path, len(rows), len(cfgs)) from None
    finally:
        journal.close()
    # one shape for every row, recorded earlier or now: the table's columns
    rows = sorted(({k: r.get(k) for k in journal.columns} for r in rows), key=lambda r: r["run"])
    return rows, journal.finish(rows)
