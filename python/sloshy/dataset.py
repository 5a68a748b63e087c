"""Data sets for learned simulators (``sloshy dataset SWEEP.toml --out DIR``).

A sweep file (see sloshy.sweep) with a [dataset] section runs every run of the sweep on Dask
and stores each one's particle positions every `every` steps, in the layout of LagrangeBench
(Toshev et al., "LagrangeBench: A Lagrangian Fluid Mechanics Benchmarking Suite", NeurIPS
2023; github.com/tumaer/lagrangebench):

    [dataset]
    splits = {train = 0.8, valid = 0.1, test = 0.1}   # shares of the runs, summing to 1
    every = 20                   # steps between stored frames (default: the runs' every)
    seed = 0                     # which runs go to which split (default 0)
    connectivity_radius = 1.5    # metadata's default_connectivity_radius (default 1.45 dx)
    out = "dataset"              # the folder, if --out is not given

DIR/train.h5, valid.h5 and test.h5 hold one group per trajectory, keyed 00000, 00001, ...
(in run order within the split), each with `position` (float32, [T, N, 2]: every particle,
fluid first, then walls in the order they were added) and `particle_type` (int32, [N]:
0 fluid, 1 wall, 2 moving wall, LagrangeBench's NodeType). DIR/metadata.json has the keys
that LagrangeBench's loader and models read (bounds, dt, write_every, dx, dim,
default_connectivity_radius, periodic_boundary_conditions, num_particles_max, the velocity and
acceleration statistics, sequence lengths and trajectory counts), and DIR/runs.csv names each
trajectory's run, parameters and split. A run of S steps stores T = S // every + 1 frames
(steps 0, every, 2 every, ...; a remainder of S is not run). Everything is written to
temporary files and renamed into place, metadata.json last: a data set with a metadata.json
is complete.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .progress import Progress
from .scenes import SceneError, _Locator, advance, read_toml
from .sweep import SweepInterrupted, _canonical, build_run, build_world, configs, dask_client

#: The keys of a sweep file's [dataset] section.
DATASET_KEYS = {
    "splits": "shares of the runs per split: {train = 0.8, valid = 0.1, test = 0.1}",
    "every": "steps between stored frames (default: the runs' every)",
    "seed": "seed of the assignment of runs to splits (default 0)",
    "connectivity_radius": "metadata's default_connectivity_radius (default 1.45 dx)",
    "out": "the data set's folder (default: --out)",
}
#: The splits, in the order they are filled and written.
SPLITS = ("train", "valid", "test")
#: LagrangeBench's particle types (lagrangebench.utils.NodeType).
FLUID, WALL, MOVING_WALL = 0, 1, 2


def check_dataset(section: Any, where: _Locator, path: Path) -> dict[str, Any]:
    """The [dataset] section, checked: every key known, the splits shares of 1."""
    if not isinstance(section, dict):
        raise SceneError(f"{path}: [dataset] must be a table")
    for key, value in section.items():
        at = f"{where.where('dataset', None, key)}dataset.{key}"
        if key not in DATASET_KEYS:
            raise SceneError(f"{at}: unknown key; known: {', '.join(DATASET_KEYS)}")
        if key == "every" and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise SceneError(f"{at}: must be a whole number >= 1, got {value!r}")
        if key == "seed" and (isinstance(value, bool) or not isinstance(value, int)):
            raise SceneError(f"{at}: must be a whole number, got {value!r}")
        if key == "connectivity_radius":
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0):
                raise SceneError(f"{at}: must be a positive length, got {value!r}")
        if key == "out" and not isinstance(value, str):
            raise SceneError(f"{at}: must be a string, got {value!r}")
    splits = section.get("splits")
    at = f"{where.where('dataset', None, 'splits')}dataset.splits"
    if not isinstance(splits, dict) or not splits:
        raise SceneError(f"{at}: give the shares of the runs, {{train = 0.8, valid = 0.1, ...}}")
    for name, share in splits.items():
        if name not in SPLITS:
            raise SceneError(f"{at}.{name}: unknown split; known: {', '.join(SPLITS)}")
        ok = isinstance(share, int | float) and not isinstance(share, bool)
        if not (ok and 0 <= share <= 1):
            raise SceneError(f"{at}.{name}: must be a share from 0 to 1, got {share!r}")
    total = sum(splits.values())
    if abs(total - 1) > 1e-9:
        raise SceneError(f"{at}: the shares must sum to 1, not {total:g}")
    return dict(section)


def split_counts(splits: dict[str, float], n: int, at: str = "dataset.splits") -> dict[str, int]:
    """How many of `n` runs each split gets: floor(share * n), and the runs left over one each
    to the splits with the largest remainders (ties: train, valid, test). A split with a
    nonzero share that gets no run is a SceneError naming it."""
    exact = {s: round(splits.get(s, 0) * n, 9) for s in SPLITS}
    counts = {s: math.floor(exact[s]) for s in SPLITS}
    left = n - sum(counts.values())
    for s in sorted(SPLITS, key=lambda s: -(exact[s] - counts[s]))[:left]:
        counts[s] += 1
    for s in SPLITS:
        if splits.get(s, 0) > 0 and counts[s] == 0:
            raise SceneError(
                f"{at}.{s}: a share of {splits[s]:g} of {n} run(s) is no run; give more runs "
                "or a larger share"
            )
    return counts


def assign(keys: list[str], splits: dict[str, float], seed: int = 0, at: str = "") -> list[str]:
    """The split of each run (by its parameter key): the runs are ordered by SHA-256 of
    "seed:key", and the first split_counts()["train"] of that order go to train, the next to
    valid, the rest to test. It depends on the parameters and the seed only, not on the order
    of the runs in the sweep file nor on the machine."""
    counts = split_counts(splits, len(keys), at or "dataset.splits")
    order = sorted(
        range(len(keys)), key=lambda i: hashlib.sha256(f"{seed}:{keys[i]}".encode()).hexdigest()
    )
    out = [""] * len(keys)
    names = [s for s in SPLITS for _ in range(counts[s])]
    for i, name in zip(order, names, strict=True):
        out[i] = name
    return out


def param_key(config: dict[str, Any]) -> str:
    """A key of a run's physics alone (scene and parameters), for assign()."""
    scene = config["builtin"] if config["builtin"] is not None else config["spec"]
    text = _canonical({"scene": scene, "overrides": config["overrides"]})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def particle_types(world) -> np.ndarray:
    """LagrangeBench's type of every particle, fluid first: 0 fluid, 1 wall, 2 a wall that
    moves or has a velocity (a lid: its particles stay but drive the flow)."""
    moving = np.asarray(world.boundary_moving, dtype=bool)
    v = np.asarray(world.boundary_velocities, dtype=float).reshape(-1, 2)
    walls = np.where(moving | (np.abs(v).max(axis=1, initial=0) > 0), MOVING_WALL, WALL)
    return np.concatenate([np.full(world.n_fluid, FLUID), walls]).astype(np.int32)


def _positions(world) -> np.ndarray:
    return np.concatenate([world.positions, world.boundary_positions]).astype(np.float32)


def run_trajectory(config: dict[str, Any]) -> dict[str, Any]:
    """Runs one configuration and returns its trajectory: `position` [T, N, 2] float32 every
    config["dataset_every"] steps for config["dataset_frames"] frames, and `particle_type`;
    never raises (a failure is the result's status and error)."""
    out: dict[str, Any] = {"run": config["run"], "warnings": "", "status": "ok", "error": ""}
    start = time.perf_counter()
    try:
        world, changes = build_run(config)
        out["warnings"] = "; ".join(code for code, _ in world.check())
        world.skip_preflight()
        every, frames = config["dataset_every"], config["dataset_frames"]
        position = np.empty((frames, world.n_fluid + world.n_boundary, 2), np.float32)
        position[0] = _positions(world)
        for k in range(1, frames):
            advance(world, changes, steps=every)
            position[k] = _positions(world)
        out |= {"position": position, "particle_type": particle_types(world)}
        out |= {"n_fluid": world.n_fluid, "n_boundary": world.n_boundary, "steps": world.steps}
    except Exception as e:  # reported with the run, and the data set is not written
        out |= {"status": "error", "error": f"{type(e).__name__}: {e}"}
    out["wall_s"] = time.perf_counter() - start
    return out


def _uniform(values: list[Any], what: str, path: Path, why: str) -> Any:
    """The one value of `values`; SceneError naming `what` if the runs differ."""
    distinct = sorted({repr(v) for v in values})
    if len(distinct) > 1:
        raise SceneError(
            f"{path}: dataset: every run needs the same {what} ({why}); these runs have "
            f"{', '.join(distinct[:4])}{', ...' if len(distinct) > 4 else ''}"
        )
    return values[0]


def plan(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The runs of a data-set sweep file, each with its split, and the data set's constants
    (dt, spacing, frames, bounds, ...). Builds every run's world (without stepping) to check,
    before anything runs, that the runs share what metadata.json states once: the time step
    (fixed), particle spacing, number of frames and periodic axes."""
    path = Path(path)
    cfgs, sweep = configs(path)
    doc, text = read_toml(path)
    where = _Locator(text, str(path))
    if "dataset" not in doc:
        raise SceneError(
            f"{path}: no [dataset] section (splits = {{train = 0.8, valid = 0.1, test = 0.1}}, "
            "every = K)"
        )
    ds = check_dataset(doc["dataset"], where, path)
    every = ds.get("every") or (cfgs[0]["every"] if cfgs else None)
    if not every:
        at = where.where("dataset", None, None)
        raise SceneError(f"{at}dataset.every: give the steps between stored frames")
    splits = assign(
        [param_key(c) for c in cfgs],
        ds["splits"],
        int(ds.get("seed", 0)),
        f"{where.where('dataset', None, 'splits')}dataset.splits",
    )
    worlds = []  # what metadata.json needs of each run's world (one world at a time)
    for c in cfgs:
        try:
            w = build_world(c)
        except (TypeError, ValueError) as e:
            raise SceneError(f"{path}: run {c['run']} ({c['overrides']}): {e}") from None
        if w.time_step != "fixed":
            raise SceneError(
                f'{path}: run {c["run"]}: dataset needs time_step = "fixed" (frames every '
                "`every` steps of one dt)"
            )
        if w.emitters() or w.outlets() or w.outside == "remove":
            raise SceneError(
                f"{path}: run {c['run']}: dataset needs a fixed set of particles (LagrangeBench "
                "stores [frames, particles, 2] per trajectory); this scene's emitters, outlets "
                'or outside = "remove" add and remove particles'
            )
        kept = {"dt": w.dt, "spacing": w.spacing, "periodic": tuple(w.periodic)}
        worlds.append(SimpleNamespace(**kept, domain=w.domain, solver=w.solver))
    dt = _uniform([w.dt for w in worlds], "dt", path, "metadata.json has one dt")
    dx = _uniform([w.spacing for w in worlds], "particle spacing", path, "one dx and radius")
    periodic = _uniform([w.periodic for w in worlds], "periodic axes", path, "one box")
    totals = [int(c["steps"]) if c["steps"] is not None else round(c["until"] / dt) for c in cfgs]
    why = "LagrangeBench reads one sequence length per split"
    frames = _uniform([t // every + 1 for t in totals], "number of frames", path, why)
    if frames < 3:
        raise SceneError(
            f"{path}: dataset: {frames} frame(s) per run (until or steps / every); an "
            "acceleration needs at least 3"
        )
    domains = [w.domain for w in worlds]
    if any(periodic) and len(set(domains)) > 1:
        raise SceneError(f"{path}: dataset: periodic runs need the same domain (one box)")
    for c, split in zip(cfgs, splits, strict=True):
        c |= {"split": split, "dataset_every": every, "dataset_frames": frames}
    radius = ds.get("connectivity_radius")
    if radius is None:  # LagrangeBench's choice: 1.45 dx to two significant digits
        radius = float(f"{1.45 * dx:.2g}")
    const = {
        "dt": dt,
        "dx": dx,
        "every": every,
        "frames": frames,
        "periodic": periodic,
        "domains": domains,
        "radius": float(radius),
        "scene": str(sweep["scene"]),
        "solvers": sorted({w.solver for w in worlds}),
        "out": ds.get("out"),
        "splits": {s: float(ds["splits"].get(s, 0)) for s in SPLITS},
        "seed": int(ds.get("seed", 0)),
        "workers": sweep.get("workers"),
        "scheduler": sweep.get("scheduler"),
    }
    return cfgs, const


def _displacement(a: np.ndarray, b: np.ndarray, box: np.ndarray | None, periodic) -> np.ndarray:
    """a - b, through the nearest periodic image on the periodic axes."""
    d = a - b
    if box is not None:
        for axis in (0, 1):
            if periodic[axis]:
                d[..., axis] -= box[axis] * np.round(d[..., axis] / box[axis])
    return d


def statistics(read, box: np.ndarray | None, periodic: tuple[bool, bool]) -> dict[str, list]:
    """vel_mean, vel_std, acc_mean, acc_std as LagrangeBench computes them
    (data_gen/lagrangebench_data/gen_dataset.py, compute_statistics_h5): over the fluid
    particles only, the velocity is the displacement between stored frames, x[t+1] - x[t]
    (length per frame, not per second), the acceleration its difference; the mean is the
    mean over trajectories of each trajectory's mean over frames and particles, per axis, and
    the std the root of the mean over trajectories of each one's mean squared deviation from
    that mean. A std below 1e-7 is set to 1. `read()` yields (position, particle_type) of
    every trajectory, positions as stored (float32); it is called twice (one trajectory in
    memory at a time)."""

    def kinematics():
        for position, ptype in read():
            x = np.asarray(position, dtype=np.float64)[:, np.asarray(ptype) == FLUID]
            vel = _displacement(x[1:], x[:-1], box, periodic)
            yield vel, vel[1:] - vel[:-1]

    means = [(v.mean(axis=(0, 1)), a.mean(axis=(0, 1))) for v, a in kinematics()]
    vel_mean, acc_mean = (np.mean([m[i] for m in means], axis=0) for i in (0, 1))
    squares = [
        (((v - vel_mean) ** 2).mean(axis=(0, 1)), ((a - acc_mean) ** 2).mean(axis=(0, 1)))
        for v, a in kinematics()
    ]
    vel_std, acc_std = (np.sqrt(np.mean([q[i] for q in squares], axis=0)) for i in (0, 1))
    return {
        "vel_mean": vel_mean.tolist(),
        "vel_std": np.where(vel_std < 1e-7, 1.0, vel_std).tolist(),
        "acc_mean": acc_mean.tolist(),
        "acc_std": np.where(acc_std < 1e-7, 1.0, acc_std).tolist(),
    }


class _SplitFiles:
    """The split files being written: temporary files in the data set's folder, renamed into
    place by commit() (and removed by discard())."""

    def __init__(self, out: Path, names: list[str]):
        import h5py

        self.out = out
        self.tmp: dict[str, Path] = {}
        self.files: dict[str, Any] = {}
        for name in names:
            fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".h5")
            os.close(fd)
            self.tmp[name] = Path(tmp)
            self.files[name] = h5py.File(tmp, "w")

    def write(self, split: str, key: str, position: np.ndarray, ptype: np.ndarray) -> None:
        g = self.files[split].create_group(key)
        g.create_dataset("position", data=position, dtype=np.float32, compression="gzip")
        g.create_dataset("particle_type", data=ptype, dtype=np.int32)

    def close(self) -> None:
        for f in self.files.values():
            f.close()
        self.files = {}

    def read(self):
        """(position, particle_type) of every trajectory written, split by split."""
        import h5py

        for tmp in self.tmp.values():
            with h5py.File(tmp, "r") as f:
                for key in sorted(f):
                    yield f[key]["position"][:], f[key]["particle_type"][:]

    def commit(self) -> list[Path]:
        from .io import _umask

        done = []
        for name, tmp in self.tmp.items():
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, self.out / f"{name}.h5")
            done.append(self.out / f"{name}.h5")
        self.tmp = {}
        return done

    def discard(self) -> None:
        self.close()
        for tmp in self.tmp.values():
            tmp.unlink(missing_ok=True)
        self.tmp = {}


def _bounds(const: dict[str, Any], files: _SplitFiles) -> list[list[float]]:
    """[[x0, x1], [y0, y1]]: the union of the runs' domains, or where a run has none, the
    extent of every stored position."""
    if all(d is not None for d in const["domains"]):
        d = np.array(const["domains"], dtype=float)
        return [[d[:, 0].min(), d[:, 2].max()], [d[:, 1].min(), d[:, 3].max()]]
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for position, _ in files.read():
        lo = np.minimum(lo, position.min(axis=(0, 1)))
        hi = np.maximum(hi, position.max(axis=(0, 1)))
    return [[float(lo[0]), float(hi[0])], [float(lo[1]), float(hi[1])]]


def make_dataset(
    path: str | Path,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: bool = True,
) -> tuple[Path, dict[str, Any], list[dict[str, Any]]]:
    """Runs the sweep file's runs on Dask (as run_sweep does) and writes the data set to
    `out` (default: [dataset] out, relative to the file). Returns the folder, the metadata and
    one row per run. A run that fails leaves the folder as it was and raises RuntimeError
    listing the failures; Ctrl-C likewise (SweepInterrupted)."""
    from dask.distributed import as_completed

    from . import __version__

    path = Path(path)
    cfgs, const = plan(path)
    if out is None:
        if const["out"] is None:
            raise SceneError(f'{path}: dataset: give --out DIR (or [dataset] out = "DIR")')
        out = path.parent / const["out"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    temporary = tuple(f".{name}." for name in (*SPLITS, "metadata.json", "runs.csv"))
    for stale in out.iterdir():  # the temporary files of a generation killed here
        if stale.name.startswith(temporary) and stale.is_file():
            stale.unlink()
    names = [s for s in SPLITS if const["splits"][s] > 0]
    keys: dict[int, str] = {}
    for s in names:
        for k, c in enumerate(c for c in cfgs if c["split"] == s):
            keys[c["run"]] = f"{k:05d}"
    files = _SplitFiles(out, names)
    results: dict[int, dict[str, Any]] = {}
    try:
        n = workers or const["workers"]
        with dask_client(scheduler or const["scheduler"], n, processes) as client:
            futures = client.map(run_trajectory, cfgs, pure=False)
            config_of = {f.key: c for f, c in zip(futures, cfgs, strict=True)}
            bar = Progress(len(cfgs)) if progress else None
            for fut in as_completed(futures):
                c = config_of[fut.key]
                try:
                    r = fut.result()
                except Exception as e:  # the worker died, or the cluster gave up on it
                    r = {"run": c["run"], "status": "lost", "error": f"{type(e).__name__}: {e}"}
                if r["status"] == "ok":
                    position, ptype = r.pop("position"), r.pop("particle_type")
                    files.write(c["split"], keys[c["run"]], position, ptype)
                results[r["run"]] = r
                failed = sum(x["status"] != "ok" for x in results.values())
                if bar is not None:
                    bar.update(len(results), f"{len(results)}/{len(cfgs)} runs, {failed} failed")
            if bar is not None:
                bar.close()
        files.close()
        failed = [results[i] for i in sorted(results) if results[i]["status"] != "ok"]
        if failed:
            lines = "; ".join(f"run {r['run']}: {r['error']}" for r in failed)
            raise RuntimeError(f"{len(failed)} of {len(cfgs)} runs failed, no data set: {lines}")
        box = None
        bounds = _bounds(const, files)
        if any(const["periodic"]):
            box = np.array([bounds[0][1] - bounds[0][0], bounds[1][1] - bounds[1][0]])
        stats = statistics(files.read, box, const["periodic"])
        counts = {s: sum(c["split"] == s for c in cfgs) for s in SPLITS}
        sizes = [results[c["run"]]["n_fluid"] + results[c["run"]]["n_boundary"] for c in cfgs]
        # the keys of LagrangeBench's metadata.json (gen_dataset.py), and a few of sloshy's
        metadata = {
            "case": const["scene"],
            "solver": ", ".join(const["solvers"]),
            "dim": 2,
            "dx": const["dx"],
            "dt": const["dt"],
            "t_end": (const["frames"] - 1) * const["every"] * const["dt"],
            "write_every": const["every"],
            "sequence_length_train": const["frames"] - 1,
            "num_trajs_train": counts["train"],
            "sequence_length_test": const["frames"] - 1,
            "num_trajs_test": counts["test"],
            "num_trajs_valid": counts["valid"],
            "num_particles_max": max(sizes),
            "periodic_boundary_conditions": list(const["periodic"]),
            "bounds": bounds,
            "default_connectivity_radius": const["radius"],
            **stats,
            "description": f"sloshy {__version__}: {len(cfgs)} runs of {path.name}; "
            "runs.csv lists each trajectory's run and parameters",
            "splits": const["splits"],
            "split_seed": const["seed"],
        }
        (out / "metadata.json").unlink(missing_ok=True)  # incomplete until written again
        files.commit()
        for s in SPLITS:
            if s not in names:
                (out / f"{s}.h5").unlink(missing_ok=True)  # of an earlier data set
        rows = _rows(cfgs, results, keys)
        _write_runs(out / "runs.csv", rows)
        from .io import _atomic_write

        _atomic_write(
            out / "metadata.json",
            lambda tmp: Path(tmp).write_text(json.dumps(metadata, indent=2) + "\n"),
        )
    except KeyboardInterrupt:
        files.discard()
        raise SweepInterrupted(out, 0, len(cfgs)) from None
    except BaseException:
        files.discard()
        raise
    return out, metadata, rows


def _rows(cfgs, results, keys) -> list[dict[str, Any]]:
    return [
        {
            "run": c["run"],
            "key": c["key"],
            "split": c["split"],
            "trajectory": keys[c["run"]],
            **c["overrides"],
            **{k: v for k, v in results[c["run"]].items() if k != "run"},
        }
        for c in cfgs
    ]


def _write_runs(path: Path, rows: list[dict[str, Any]]) -> None:
    from .io import _atomic_write

    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            w.writerows(rows)

    _atomic_write(path, write)
