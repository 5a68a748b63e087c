"""Checkpoints: the whole state of a world, to continue a run later exactly where it stopped.

``SphWorld.save(path)`` writes one .npz file (atomically: a temporary file is renamed over the
old checkpoint, so an interrupted write never corrupts it), ``SphWorld.load(path)`` reads it
back, and pickling goes through the same state. A world restored from a checkpoint continues
bitwise identically to one that never stopped: particles are restored in insertion order, and
every step re-sorts them into the same canonical order from their positions alone.

A checkpoint stores the sloshy version that wrote it and its format number. ``load`` reads the
formats in ``COMPATIBLE`` whichever version wrote them (a resumed run then continues bitwise only
if the physics did not change between the versions), and refuses any other format with a
message naming both versions. A truncated or corrupted file raises ValueError naming the file
and what is wrong.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ._core import SphWorld, __version__
from .io import _atomic_write, damaged, load_npz

#: The format this version writes (2: the walls' motion laws and the viscosity model's
#: parameters, which a reader of format 1 cannot take; 3: the open boundaries, the fluid's
#: stable ids and the `outside` parameter).
FORMAT = 3
#: The formats this version reads (the state they hold means the same; format 1 has no
#: motion laws, formats 1 and 2 no open boundaries: their fluid ids are 0, 1, ...).
COMPATIBLE = (1, 2, 3)
#: The arrays every checkpoint holds (besides "meta", its JSON header).
_ARRAYS = ("positions", "velocities", "boundary_positions", "boundary_velocities",
           "boundary_moving")  # fmt: skip


# solver-state fields of checkpoints written before the core exposed solver_state()
_OLD_SOLVER_KEYS = {"densities": "densities", "dfsph_stiffness": "stiffness"}
_SOLVER_PREFIX = "solver."
# where the neighbour lists were built (world.neighbor_state()), with neighbor_lists
_NEIGHBORS = "neighbors.build"
# the walls' motion laws (world.boundary_motions()), with any
_MOTIONS, _MOTION_LAW, _MOTION_ANCHORS = "motions", "boundary.law", "boundary.anchors"
# the open boundaries (world.open_state()): the ids as an array, the rest in the header
_IDS, _OPEN = "fluid_ids", "open"


def state(world: SphWorld) -> dict[str, Any]:
    """Everything needed to rebuild `world`: parameters, particles, clock, the state its
    solver carries between steps (``world.solver_state()``, stored as ``solver.<field>``) and,
    with neighbour lists, where they were built (``world.neighbor_state()``)."""
    steps, time, carry = world.clock
    solver = {_SOLVER_PREFIX + k: v for k, v in world.solver_state().items()}
    build = world.neighbor_state()
    if build is not None:
        solver[_NEIGHBORS] = build
    motions = world.boundary_motions()
    if motions["motions"]:
        solver[_MOTIONS] = motions["motions"]
        solver[_MOTION_LAW] = motions["law"]
        solver[_MOTION_ANCHORS] = motions["anchors"]
    open_state = world.open_state()
    solver[_IDS] = open_state.pop("fluid_ids")
    solver[_OPEN] = open_state
    return solver | {
        "format": FORMAT,
        "version": __version__,
        "parameters": world.parameters(),
        "positions": world.positions,
        "velocities": world.velocities,
        "boundary_positions": world.boundary_positions,
        "boundary_velocities": world.boundary_velocities,
        "boundary_moving": world.boundary_moving,
        "steps": int(steps),
        "time": float(time),
        "time_carry": float(carry),
    }


def check_version(s: dict[str, Any], source: str = "checkpoint") -> None:
    """Refuses a state of a format this version cannot read, naming the version that wrote it."""
    fmt, version = s.get("format"), s.get("version")
    if fmt in COMPATIBLE:
        return
    if not isinstance(version, str):
        raise ValueError(f"{source}: not a sloshy checkpoint (format {fmt!r}, no sloshy version)")
    formats = ", ".join(map(str, COMPATIBLE))
    raise ValueError(
        f"{source}: written by sloshy {version} in checkpoint format {fmt!r}; this sloshy "
        f"{__version__} reads format {formats} only: load it with sloshy {version}, or rerun "
        "the scene"
    )


def from_state(s: dict[str, Any]) -> SphWorld:
    """The world a :func:`state` dict describes."""
    check_version(s)
    params = dict(s["parameters"])
    world = SphWorld(**params)
    if len(s["boundary_positions"]):
        _add_boundary(world, s)
    if len(s["positions"]):
        world.add_fluid(s["positions"], s["velocities"])
    solver = {k[len(_SOLVER_PREFIX) :]: v for k, v in s.items() if k.startswith(_SOLVER_PREFIX)}
    solver |= {new: s[old] for old, new in _OLD_SOLVER_KEYS.items() if old in s}
    if solver:
        world.set_solver_state({k: np.asarray(v, dtype=float) for k, v in solver.items()})
    if _IDS in s:
        o = dict(s[_OPEN])
        # a JSON header gives lists where open_state() gave tuples
        o["emitters"] = [e | {"rows": [tuple(r) for r in e["rows"]]} for e in o["emitters"]]
        world.set_open_state(o | {"fluid_ids": np.asarray(s[_IDS], dtype=np.int64)})
    if _NEIGHBORS in s and world.neighbor_lists:
        world.set_neighbor_state(np.asarray(s[_NEIGHBORS], dtype=float))
    # a clock past step 0 is a run in progress, which the core does not check again
    world.set_clock(int(s["steps"]), float(s["time"]), float(s.get("time_carry", 0.0)))
    return world


def _add_boundary(world: SphWorld, s: dict[str, Any]) -> None:
    """The walls of state `s`, in insertion order: those that follow a motion law from their
    anchors (where the law puts them at time 0; the clock, set afterwards, moves them to
    theirs), in runs of consecutive particles of one law."""
    x, v, moving = s["boundary_positions"], s["boundary_velocities"], s["boundary_moving"]
    law = np.asarray(s.get(_MOTION_LAW, np.full(len(x), -1)), dtype=np.int64)
    motions = s.get(_MOTIONS, [])
    anchors = s.get(_MOTION_ANCHORS)
    # runs of one law and one moving flag (a law set on a live world may span both)
    step = (np.diff(law) != 0) | (np.diff(np.asarray(moving, dtype=np.int8)) != 0)
    cuts = [0, *(np.flatnonzero(step) + 1).tolist(), len(x)]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if law[a] < 0:
            world.add_boundary(x[a:b], velocity=v[a:b], moving=moving[a:b])
        else:
            world.add_boundary(anchors[a:b], moving=bool(moving[a]), motion=motions[law[a]])


def save(world: SphWorld, path: str | Path) -> Path:
    """Writes the checkpoint of `world` to `path` (.npz), atomically."""
    path = Path(path)
    s = state(world)
    arrays = {k: v for k, v in s.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in s.items() if not isinstance(v, np.ndarray)}
    _atomic_write(path, lambda tmp: np.savez(tmp, meta=json.dumps(meta), **arrays))
    return path


def load(path: str | Path) -> SphWorld:
    """The world saved at `path` by :func:`save`. ValueError naming the file if it is damaged
    (truncated, corrupted: every member is checked against its CRC-32) or of a format this
    version cannot read; FileNotFoundError if there is none."""
    path = Path(path)
    arrays = load_npz(path, "checkpoint")
    try:
        meta = json.loads(str(arrays.pop("meta")))
        if not isinstance(meta, dict):
            raise TypeError(f"its header is a {type(meta).__name__}, not a table")
    except (KeyError, ValueError, TypeError) as e:
        raise damaged(path, "checkpoint", f"no readable header: {e}") from None
    check_version(meta, str(path))
    missing = [k for k in (*_ARRAYS, "parameters", "steps", "time") if k not in arrays | meta]
    if missing:
        raise damaged(path, "checkpoint", f"no {', '.join(missing)}")
    s = meta | arrays
    p = s["parameters"]
    try:
        for key in ("gravity", "domain", "periodic", "body_force"):
            if isinstance(p.get(key), list):
                p[key] = tuple(p[key])
        return from_state(s)
    except (AttributeError, KeyError, OverflowError, TypeError, ValueError) as e:
        raise damaged(path, "checkpoint", e) from None
