"""Frame output: a series of snapshots of a world, for ParaView (VTK + .pvd), NumPy (.npz) or
HDF5 (h5py), and reading them back.

Every frame holds all particles, fluid first, then walls, with positions, velocities, density,
pressure (float64), particle kind (int8 in every format: 0 fluid, 1 wall), the simulated time
and the step, and as field data the smoothing length `h`, the particle `mass`, the `kernel`
name and the particle `spacing` (what ParaView's SPH interpolation needs): .vtu field data,
.npz scalar entries, HDF5 attributes.

Every format is crash-safe in the same way: each frame's file is written to a temporary name
and renamed into place, and then the index (series.pvd, frames.h5) is rewritten the same way,
so whenever a run stops (Ctrl-C, an exception, SIGKILL) the folder holds an index that opens
and lists exactly the complete frames. HDF5 output is frames.h5, the index, whose
/frames/00000, ... are external links to one small HDF5 file per frame in frames.h5.d/ (h5py
follows them: f["frames/00000/positions"]), plus frames.xdmf, an XDMF temporal collection of
Polyvertex grids that ParaView opens (File > Open > frames.xdmf, an Xdmf reader); it is
rewritten right after the index, so an interrupted run can leave it one frame behind
frames.h5, never ahead. No frame's data is ever rewritten (the two indexes are: about 45 ms
at 2,000 frames). A frame file that is truncated or corrupted raises ValueError naming the
file and the problem.

    writer = sloshy.io.writer("out/", "vtk")   # replaces the frames in out/
    writer.write(world)          # one frame
    writer.close()
    sloshy.io.writer("out/", "vtk", append=True)   # continues the series there
    frames = sloshy.io.read_frames("out/")   # lazy sequence of dicts, any of the formats
    len(frames), frames[-1], [f["time"] for f in frames]   # each frame read when asked for
"""

from __future__ import annotations

import abc
import os
import re
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, overload

import numpy as np

from ._core import SphWorld

FORMATS = ("vtk", "npz", "hdf5")
FLUID, WALL = 0, 1
#: The dtype of `kind` in frames of every format.
KIND_DTYPE = np.int8
#: The per-particle fields of a frame ("id": a fluid particle's stable id, ``world.fluid_ids``,
#: and a wall particle's boundary index; frames written before ids existed read as 0, 1, ...
#: within each kind, which is what they were then).
FIELDS = ("positions", "velocities", "density", "pressure", "kind", "id")
#: The scalars every frame carries as field data (older frames may lack them).
FIELD_DATA = ("h", "mass", "spacing", "kernel")


def frame_arrays(world: SphWorld) -> dict[str, Any]:
    """The frame of `world` now: every particle, fluid rows first, then walls."""
    nf, nb = world.n_fluid, world.n_boundary
    return {
        "positions": np.vstack([world.positions, world.boundary_positions]).reshape(-1, 2),
        "velocities": np.vstack([world.velocities, world.boundary_velocities]).reshape(-1, 2),
        "density": np.concatenate([world.densities, world.boundary_densities]),
        "pressure": np.concatenate([world.pressures, world.boundary_pressures]),
        "kind": np.concatenate([np.full(nf, FLUID, KIND_DTYPE), np.full(nb, WALL, KIND_DTYPE)]),
        "id": np.concatenate([world.fluid_ids, np.arange(nb, dtype=np.int64)]),
        "time": float(world.time),
        "step": int(world.steps),
        "h": float(world.h),
        "mass": float(world.mass),
        "spacing": float(world.spacing),
        "kernel": str(world.kernel),
    }


#: Exceptions that say the path itself is wrong (missing, a folder, not allowed), not its
#: contents: they pass through unchanged.
_PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)


def damaged(path: str | Path, what: str, error: BaseException | str) -> ValueError:
    """The error for a damaged file: names the file, what it should be and what is wrong."""
    detail = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    return ValueError(f"{path}: damaged {what} (truncated or corrupted?): {detail}")


def load_npz(path: str | Path, what: str) -> dict[str, np.ndarray]:
    """Every array of the .npz file `path`, after checking every member against its CRC-32 (a
    flipped byte anywhere in a member is found, whatever part of it numpy reads). ValueError
    naming the file if it is damaged; a missing file raises FileNotFoundError."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
        if bad is None:
            with np.load(path, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
    except _PATH_ERRORS:
        raise
    except Exception as e:  # zipfile, zlib, numpy and struct errors of a damaged file
        raise damaged(path, what, e) from None
    raise damaged(path, what, f"{bad} fails its CRC check")


#: The files :func:`read_particles` reads, by suffix.
PARTICLE_FILES = (".csv", ".txt", ".npz", ".vtu")
_CSV_NAMES = {"x": 0, "y": 1, "vx": 2, "u": 2, "vy": 3, "v": 3}


def read_particles(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Particle positions (N, 2) and velocities ((N, 2), or None when the file has none) from
    a file, for a world's ``add_fluid`` or a scene file's ``[[fluid]] file = ...``:

    - ``.csv`` / ``.txt``: comma-separated rows ``x, y`` or ``x, y, vx, vy``, optionally under a
      header line naming the columns (``x``, ``y``, and ``vx``, ``vy`` or ``u``, ``v``, in any
      order; other columns are ignored); ``#`` starts a comment;
    - ``.npz``: arrays ``positions`` and optionally ``velocities``; a sloshy frame (it has
      ``kind``) gives its fluid rows, so a run can start from another run's frame;
    - ``.vtu``: the points (x, y), and the point data ``velocity`` if present; a sloshy VTK
      frame gives its fluid rows.

    ValueError naming the file if it cannot be read as particles (no rows, a row of another
    length, non-finite values, velocities of another count); FileNotFoundError if there is none.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in PARTICLE_FILES:
        raise ValueError(
            f"{path}: particle files are {', '.join(PARTICLE_FILES)}, got {suffix or 'no suffix'!r}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such particle file")
    vel: np.ndarray | None
    if suffix in (".csv", ".txt"):
        x, vel = _read_particle_csv(path)
    elif suffix == ".npz":
        a = load_npz(path, "particle file")
        if "positions" not in a:
            raise ValueError(f"{path}: no array 'positions' (has {', '.join(sorted(a)) or 'none'})")
        x, vel = np.asarray(a["positions"]), a.get("velocities")
        if "kind" in a:
            fluid = np.asarray(a["kind"]).ravel() == FLUID
            x, vel = x[fluid], None if vel is None else np.asarray(vel)[fluid]
    else:
        m = _read_vtu(path)
        x, vel = m.points[:, :2], m.point_data.get("velocity")
        vel = None if vel is None else np.asarray(vel)[:, :2]
        if "kind" in m.point_data:
            fluid = np.asarray(m.point_data["kind"]).ravel() == FLUID
            x, vel = x[fluid], None if vel is None else vel[fluid]
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 2 or len(x) == 0:
        raise ValueError(f"{path}: positions must be (N, 2) with N >= 1, got shape {x.shape}")
    if vel is not None:
        vel = np.asarray(vel, dtype=np.float64)
        if vel.shape != x.shape:
            raise ValueError(f"{path}: velocities have shape {vel.shape}, positions {x.shape}")
    for name, a in (("positions", x), ("velocities", vel)):
        if a is not None and not np.isfinite(a).all():
            row = int(np.argwhere(~np.isfinite(a))[0][0])
            raise ValueError(f"{path}: {name} are not all finite (row {row})")
    return np.ascontiguousarray(x), None if vel is None else np.ascontiguousarray(vel)


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _read_particle_csv(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Rows x, y[, vx, vy] of a CSV file, under an optional header naming the columns."""
    rows: list[list[str]] = []
    header: list[str] | None = None
    for k, line in enumerate(path.read_text().splitlines(), 1):
        cells = [c.strip() for c in line.split("#", 1)[0].split(",")]
        if cells == [""]:
            continue
        if header is None and not rows and not all(map(_is_float, cells)):
            header = [c.lower() for c in cells]
            continue
        rows.append(cells)
        if len(cells) != len(rows[0]):
            raise ValueError(f"{path}:{k}: {len(cells)} columns, the first row has {len(rows[0])}")
    if header is None:
        cols = {2: [0, 1], 4: [0, 1, 2, 3]}.get(len(rows[0]) if rows else 2)
        if cols is None:
            raise ValueError(
                f"{path}: rows of x, y or x, y, vx, vy (or a header naming the columns), "
                f"got {len(rows[0])} columns"
            )
    else:
        named = {_CSV_NAMES[c]: i for i, c in enumerate(header) if c in _CSV_NAMES}
        if 0 not in named or 1 not in named or (2 in named) != (3 in named):
            raise ValueError(
                f"{path}: the header must name x and y (and vx, vy or u, v together), "
                f"got {', '.join(header)}"
            )
        cols = [named[c] for c in sorted(named)]
        if rows and len(rows[0]) != len(header):
            raise ValueError(
                f"{path}: the header has {len(header)} columns, the rows {len(rows[0])}"
            )
    try:
        a = np.array([[float(r[c]) for c in cols] for r in rows], dtype=np.float64)
    except ValueError as e:
        raise ValueError(f"{path}: not a number: {e}") from None
    a = a.reshape(-1, len(cols))
    return a[:, :2], (a[:, 2:4] if len(cols) == 4 else None)


def _checked_frame(f: dict[str, Any], path: Path) -> dict[str, Any]:
    """Frame `f` read from `path`, with every field present and of consistent shape."""
    missing = [k for k in (*FIELDS, "time", "step") if k not in f and k != "id"]
    if missing:
        raise damaged(path, "frame", f"no {', '.join(missing)}")
    n = len(f["kind"])
    if "id" not in f:
        kind = np.asarray(f["kind"]).ravel()
        ids = np.zeros(n, np.int64)
        for k in (FLUID, WALL):
            ids[kind == k] = np.arange(np.count_nonzero(kind == k))
        f = f | {"id": ids}
    for k in FIELDS:
        shape = (n, 2) if k in ("positions", "velocities") else (n,)
        if np.shape(f[k]) != shape:
            raise damaged(path, "frame", f"{k} has shape {np.shape(f[k])}, expected {shape}")
    try:
        time, step = float(np.asarray(f["time"]).ravel()[0]), int(np.asarray(f["step"]).ravel()[0])
    except (IndexError, TypeError, ValueError) as e:
        raise damaged(path, "frame", f"time or step unreadable: {e}") from None
    extra: dict[str, Any] = {}
    try:
        for k in ("h", "mass", "spacing"):
            if k in f:
                extra[k] = float(np.asarray(f[k]).ravel()[0])
        if "kernel" in f:
            extra["kernel"] = _text(f["kernel"])
    except (IndexError, TypeError, ValueError, UnicodeDecodeError) as e:
        raise damaged(path, "frame", f"field data unreadable: {e}") from None
    kind = np.asarray(f["kind"]).astype(KIND_DTYPE)
    ids = np.asarray(f["id"]).astype(np.int64)
    return f | {"kind": kind, "id": ids, "time": time, "step": step} | extra


def _text(v: Any) -> str:
    """A string stored as str, bytes, a 0-d string array or a uint8 array of its characters."""
    if isinstance(v, bytes):
        return v.decode()
    a = np.asarray(v)
    if a.dtype.kind in "ui":
        return a.astype(np.uint8).tobytes().decode()
    if a.dtype.kind == "S":
        return a.ravel()[0].decode()
    return str(a.ravel()[0]) if a.ndim else str(a[()])


def _read_npz_frame(path: Path) -> dict[str, Any]:
    return _checked_frame(load_npz(path, "frame"), path)


def _read_vtu(path: Path):
    """The meshio mesh of frame file `path`; ValueError naming it if it is damaged."""
    import meshio.vtu

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such frame file")
    try:
        # the .vtu reader itself: meshio.read() prints and exits the process on a bad file
        return meshio.vtu.read(str(path))
    except _PATH_ERRORS:
        raise
    except Exception as e:  # meshio, XML, base64 and zlib errors of a damaged file
        raise damaged(path, "frame", e) from None


def _read_vtu_frame(path: Path, t: float) -> dict[str, Any]:
    m = _read_vtu(path)
    pd = m.point_data
    try:
        f = {
            "positions": m.points[:, :2],
            "velocities": pd["velocity"][:, :2],
            "density": pd["density"],
            "pressure": pd["pressure"],
            "kind": pd["kind"],
            "time": t,
            **({"id": pd["id"]} if "id" in pd else {}),
            "step": pd["step"][:1] if "step" in pd and len(pd["step"]) else -1,
        } | {k: m.field_data[k] for k in FIELD_DATA if k in m.field_data}
    except (KeyError, IndexError, TypeError) as e:
        raise damaged(path, "frame", f"missing or malformed field {e}") from None
    return _checked_frame(f, path)


def _read_pvd(index: Path) -> list[tuple[float, str]]:
    """(time, file name) of every data set in the .pvd index `index`."""
    try:
        root = ET.parse(index).getroot()
        entries = [
            (float(ds.get("timestep", "nan")), ds.get("file", "")) for ds in root.iter("DataSet")
        ]
    except _PATH_ERRORS:
        raise
    except Exception as e:  # XML errors, a timestep that is not a number
        raise damaged(index, "ParaView series index", e) from None
    for _, name in entries:
        if not name or not (index.parent / name).is_file():
            raise damaged(index, "ParaView series index", f"lists {name!r}, which is missing")
    return entries


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write) -> None:
    """Calls write(tmp_path), then renames the temporary file to `path` (atomic on POSIX)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_FRAME_FILE = re.compile(r"frame_\d{5,}\.(vtu|npz)")
#: The HDF5 index, the folder of its per-frame files, and the XDMF file beside them.
H5_INDEX, H5_DIR, XDMF = "frames.h5", "frames.h5.d", "frames.xdmf"
_H5_FRAME_FILE = re.compile(r"(frame_\d{5,}\.h5)|(\.frame_\d{5,}\.h5\..*\.h5)")


#: The temporary files _atomic_write leaves behind a writer killed mid-write.
_STALE = re.compile(r"\.(frame_\d{5,}\.(vtu|npz)|series\.pvd|frames\.h5|frames\.xdmf)\..+")


def _clear(out: Path) -> None:
    """Removes the frame output of any format from folder `out` (nothing else), and the
    temporary files of a writer killed there."""
    for p in out.iterdir():
        if p.is_file() and (
            _FRAME_FILE.fullmatch(p.name)
            or _STALE.fullmatch(p.name)
            or p.name in ("series.pvd", H5_INDEX, XDMF)
        ):
            p.unlink()
    h5dir = out / H5_DIR
    if h5dir.is_dir():
        for p in h5dir.iterdir():
            if _H5_FRAME_FILE.fullmatch(p.name):
                p.unlink()
        if not any(h5dir.iterdir()):
            h5dir.rmdir()


class _Writer(abc.ABC):
    """Writes frames into folder `out`. A new writer replaces the frames (of any format)
    already there; with append=True it continues their series instead, dropping frames later
    than `after` (the time of the checkpoint a run resumes from, if given)."""

    def __init__(self, out: str | Path, append: bool = False, after: float | None = None):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        #: (time, step) of every frame in the series, in order
        self.frames: list[tuple[float, int]] = []
        if append:
            self._open_existing(after)
        else:
            _clear(self.out)
        self.count = 0  # frames written by this writer

    @property
    def last(self) -> tuple[float, int] | None:
        """(time, step) of the series' last frame, or None."""
        return self.frames[-1] if self.frames else None

    def write(self, world: SphWorld) -> Path:
        f = frame_arrays(world)
        path = self._write(f, len(self.frames))
        self.frames.append((f["time"], f["step"]))
        self.count += 1
        return path

    @abc.abstractmethod
    def _open_existing(self, after: float | None) -> None:
        """Reads the series already in the folder into self.frames (and drops later frames)."""

    @abc.abstractmethod
    def _write(self, f: dict[str, Any], k: int) -> Path:
        """Writes frame number k; returns its file."""

    def close(self) -> None:  # noqa: B027 (only the HDF5 writer holds a file open)
        """Finishes the series (every frame is already complete on disk)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _later(t: float, after: float | None) -> bool:
    return after is not None and t > after * (1 + 1e-12) + 1e-300


def _add_vtu_field_data(path: str, f: dict[str, Any]) -> None:
    """Adds the frame's field data (h, mass, spacing, the kernel's name as a UInt8 array of
    its characters, and TimeValue, which ParaView reads as the time) to the .vtu file `path`,
    whose field data meshio's writer drops."""
    arrays = [("TimeValue", "Float64", repr(float(f["time"])), 1)]
    arrays += [(k, "Float64", repr(float(f[k])), 1) for k in ("h", "mass", "spacing")]
    name = f["kernel"].encode()
    arrays.append(("kernel", "UInt8", " ".join(str(c) for c in name), len(name)))
    xml = "".join(
        f'<DataArray type="{t}" Name="{k}" NumberOfTuples="{n}" format="ascii">{v}</DataArray>'
        for k, t, v, n in arrays
    )
    data = Path(path).read_bytes()
    tag = re.search(rb"<UnstructuredGrid[^>]*>", data)
    if tag is None:
        raise RuntimeError(f"{path}: meshio wrote no UnstructuredGrid")
    pos = tag.end()
    Path(path).write_bytes(data[:pos] + f"<FieldData>{xml}</FieldData>".encode() + data[pos:])


class VtkWriter(_Writer):
    """frame_00000.vtu ... (VTK XML unstructured grids, written by meshio) and series.pvd,
    the time-series index ParaView opens."""

    def __init__(self, out: str | Path, append: bool = False, after: float | None = None):
        self.entries: list[tuple[float, str]] = []
        super().__init__(out, append, after)

    def _open_existing(self, after: float | None) -> None:
        index = self.out / "series.pvd"
        if not index.exists():
            return
        for t, name in _read_pvd(index):
            if _later(t, after):
                (self.out / name).unlink(missing_ok=True)
                continue
            step = _read_vtu_frame(self.out / name, t)["step"]
            self.entries.append((t, name))
            self.frames.append((t, step))
        self._write_index()

    def _write(self, f: dict[str, Any], k: int) -> Path:
        import meshio

        n = len(f["kind"])
        points = np.column_stack([f["positions"], np.zeros(n)])
        mesh = meshio.Mesh(
            points,
            [("vertex", np.arange(n).reshape(-1, 1))],
            point_data={
                "velocity": np.column_stack([f["velocities"], np.zeros(n)]),
                "density": f["density"],
                "pressure": f["pressure"],
                "kind": f["kind"].astype(KIND_DTYPE),
                "id": np.asarray(f["id"], np.int64),
                # meshio's .vtu writer drops field data, so the frame's time and step travel
                # as constant point arrays (zlib makes them nearly free); ParaView also gets
                # the time from series.pvd
                "time": np.full(n, f["time"]),
                "step": np.full(n, f["step"], np.int64),
            },
        )
        path = self.out / f"frame_{k:05d}.vtu"

        def write(tmp):
            meshio.write(tmp, mesh, file_format="vtu", binary=True)
            _add_vtu_field_data(tmp, f)

        _atomic_write(path, write)
        self.entries.append((f["time"], path.name))
        self._write_index()
        return path

    def _write_index(self) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1")
        coll = ET.SubElement(root, "Collection")
        for t, name in self.entries:
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=name)
        tree = ET.ElementTree(root)
        _atomic_write(self.out / "series.pvd", lambda tmp: tree.write(tmp, xml_declaration=True))


class NpzWriter(_Writer):
    """frame_00000.npz ... (numpy.savez), one per frame."""

    def _open_existing(self, after: float | None) -> None:
        for p in _npz_files(self.out):
            f = _read_npz_frame(p)
            t, step = f["time"], f["step"]
            if _later(t, after):
                p.unlink()
            else:
                self.frames.append((t, step))

    def _write(self, f: dict[str, Any], k: int) -> Path:
        path = self.out / f"frame_{k:05d}.npz"
        _atomic_write(path, lambda tmp: np.savez(tmp, **f))
        return path


class Hdf5Writer(_Writer):
    """frames.h5, the index: group /frames with external links 00000, ... to one HDF5 file
    per frame, frames.h5.d/frame_00000.h5, ... (a dataset per field at its root, the
    Polyvertex connectivity `vertices` for XDMF, and time, step, h, mass, spacing and kernel
    as its attributes), and datasets /time and /step of
    every frame; plus frames.xdmf, the XDMF description ParaView opens. A frame's file is
    written to a temporary name and renamed, then frames.h5 and frames.xdmf are rewritten the
    same way: the index opens and lists only complete frames whenever the writer stops."""

    def __init__(self, out: str | Path, append: bool = False, after: float | None = None):
        import h5py

        self._h5py = h5py
        #: (time, step, file name relative to out, number of particles) of every frame
        self.entries: list[tuple[float, int, str, int]] = []
        #: the XDMF <Grid> of every frame, serialised once (frames.xdmf is their concatenation)
        self.grids: list[bytes] = []
        super().__init__(out, append, after)
        self.path = self.out / H5_INDEX

    def _open_existing(self, after: float | None) -> None:
        index = self.out / H5_INDEX
        if not index.exists():
            return
        for i, (key, frame) in enumerate(_h5_entries(index)):
            f = frame()
            if _later(f["time"], after):
                if key is not None:
                    (self.out / key).unlink(missing_ok=True)
                continue
            if key is None:  # a frame of the older one-file layout: moved to its own file
                key = self._write_frame_file(f, i)
            self._add(f, key)
            self.frames.append((f["time"], f["step"]))
        self._write_index()

    def _write_frame_file(self, f: dict[str, Any], k: int) -> str:
        name = f"{H5_DIR}/frame_{k:05d}.h5"

        def write(tmp):
            with self._h5py.File(tmp, "w") as h:
                for field in FIELDS:
                    h.create_dataset(field, data=f[field], compression="gzip", compression_opts=1)
                # the Polyvertex connectivity frames.xdmf needs (XDMF readers require it)
                h.create_dataset(
                    "vertices",
                    data=np.arange(len(f["kind"]), dtype=np.int32).reshape(-1, 1),
                    compression="gzip",
                    shuffle=True,
                )
                h.attrs["time"] = f["time"]
                h.attrs["step"] = f["step"]
                for key in FIELD_DATA:
                    if key in f:
                        h.attrs[key] = f[key]

        _atomic_write(self.out / name, write)
        return name

    def _write(self, f: dict[str, Any], k: int) -> Path:
        name = self._write_frame_file(f, k)
        self._add(f, name)
        self._write_index()
        return self.out / name

    def _add(self, f: dict[str, Any], name: str) -> None:
        entry = (f["time"], f["step"], name, len(f["kind"]))
        self.entries.append(entry)
        attrs = {key: f[key] for key in FIELD_DATA if key in f}
        self.grids.append(ET.tostring(_xdmf_grid(len(self.grids), *entry, attrs)))

    def _write_index(self) -> None:
        def write(tmp):
            with self._h5py.File(tmp, "w") as h:
                g = h.create_group("frames")
                for k, (_, _, name, _) in enumerate(self.entries):
                    g[f"{k:05d}"] = self._h5py.ExternalLink(name, "/")
                h.create_dataset("time", data=np.array([e[0] for e in self.entries], float))
                h.create_dataset("step", data=np.array([e[1] for e in self.entries], np.int64))
                h.attrs["layout"] = "sloshy frames: one external link per frame"

        _atomic_write(self.out / H5_INDEX, write)
        doc = b"".join([_XDMF_HEAD, *self.grids, _XDMF_TAIL])
        _atomic_write(self.out / XDMF, lambda tmp: Path(tmp).write_bytes(doc))


#: frames.xdmf around its grids: XDMF 3, a temporal collection of Polyvertex grids
_XDMF_HEAD = (
    b"<?xml version='1.0' encoding='us-ascii'?>\n<Xdmf Version=\"3.0\"><Domain>"
    b'<Grid Name="frames" GridType="Collection" CollectionType="Temporal">\n'
)
_XDMF_TAIL = b"</Grid></Domain></Xdmf>\n"


def _xdmf_grid(k: int, t: float, step: int, name: str, n: int, attrs: dict[str, Any]) -> ET.Element:
    """The XDMF <Grid> of HDF5 frame number k (time t, n particles, file `name`, relative to
    the folder): data items point into the frame's own file, not through the index's links,
    and the field data (h, mass, spacing, kernel) and step are <Information> elements."""

    def item(parent, field, dims, number_type, precision):
        d = ET.SubElement(
            parent,
            "DataItem",
            Format="HDF",
            NumberType=number_type,
            Precision=str(precision),
            Dimensions=dims,
        )
        d.text = f"{name}:/{field}"

    grid = ET.Element("Grid", Name=f"frame_{k:05d}", GridType="Uniform")
    ET.SubElement(grid, "Time", Value=repr(float(t)))
    topo = ET.SubElement(
        grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n), NodesPerElement="1"
    )
    item(topo, "vertices", f"{n} 1", "Int", 4)
    item(ET.SubElement(grid, "Geometry", GeometryType="XY"), "positions", f"{n} 2", "Float", 8)
    for field, label, kind, dims, nt, prec in (
        ("velocities", "velocity", "Vector", f"{n} 2", "Float", 8),
        ("density", "density", "Scalar", str(n), "Float", 8),
        ("pressure", "pressure", "Scalar", str(n), "Float", 8),
        ("kind", "kind", "Scalar", str(n), "Int", 1),
        ("id", "id", "Scalar", str(n), "Int", 8),
    ):
        at = ET.SubElement(grid, "Attribute", Name=label, AttributeType=kind, Center="Node")
        item(at, field, dims, nt, prec)
    ET.SubElement(grid, "Information", Name="step", Value=str(int(step)))
    for key, v in attrs.items():
        ET.SubElement(grid, "Information", Name=key, Value=v if key == "kernel" else repr(v))
    grid.tail = "\n"
    return grid


def writer(
    out: str | Path, fmt: str = "vtk", append: bool = False, after: float | None = None
) -> _Writer:
    """A frame writer of format `fmt` ("vtk", "npz" or "hdf5") into folder `out`: a new series
    (replacing the frames there), or with append=True the continuation of the one there
    (frames later than time `after` dropped)."""
    if fmt == "vtk":
        return VtkWriter(out, append, after)
    if fmt == "npz":
        return NpzWriter(out, append, after)
    if fmt == "hdf5":
        return Hdf5Writer(out, append, after)
    raise ValueError(f"format: must be one of {', '.join(FORMATS)}, got {fmt!r}")


def _npz_files(out: Path) -> list[Path]:
    return sorted(p for p in out.glob("frame_*.npz") if _FRAME_FILE.fullmatch(p.name))


def _h5_entries(index: Path) -> list[tuple[str | None, Callable[[], dict[str, Any]]]]:
    """(file name relative to the folder, or None for a frame stored in the index itself (the
    older layout), and a function that reads it) of every frame listed in the HDF5 index."""
    import h5py

    try:
        with h5py.File(index, "r") as f:
            frames = f["frames"]
            names = sorted(frames)
            links = [frames.get(n, getlink=True) for n in names]
    except _PATH_ERRORS:
        raise
    except Exception as e:  # h5py's errors of a damaged file, a missing group
        raise damaged(index, "HDF5 frame file", e) from None
    entries: list[tuple[str | None, Callable[[], dict[str, Any]]]] = []
    for name, link in zip(names, links, strict=True):
        if isinstance(link, h5py.ExternalLink):
            path = index.parent / link.filename
            entries.append((link.filename, lambda p=path, g=link.path: _read_h5_group(p, g)))
        else:
            entries.append((None, lambda g=f"frames/{name}": _read_h5_group(index, g)))
    return entries


def _read_h5_group(path: Path, group: str) -> dict[str, Any]:
    import h5py

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such frame file")
    try:
        with h5py.File(path, "r") as f:
            g = f[group]
            frame = {k: g[k][()] for k in g if k in FIELDS} | dict(g.attrs)
    except _PATH_ERRORS:
        raise
    except Exception as e:  # h5py's errors of a damaged file, a missing group or attribute
        raise damaged(path, "HDF5 frame file", e) from None
    return _checked_frame(frame, path)


class Frames(Sequence[dict[str, Any]]):
    """The frames of a folder, read one at a time when indexed or iterated (nothing is kept
    in memory): len(), frames[i], frames[-1], slices (another lazy Frames) and iteration."""

    def __init__(self, readers: Sequence[Callable[[], dict[str, Any]]]):
        self._readers = list(readers)

    def __len__(self) -> int:
        return len(self._readers)

    @overload
    def __getitem__(self, i: int) -> dict[str, Any]: ...
    @overload
    def __getitem__(self, i: slice) -> Frames: ...
    def __getitem__(self, i: int | slice) -> dict[str, Any] | Frames:
        if isinstance(i, slice):
            return Frames(self._readers[i])
        return self._readers[i]()

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for read in self._readers:
            yield read()

    def __repr__(self) -> str:
        return f"<sloshy.io.Frames: {len(self)} frames>"


def read_frames(out: str | Path) -> Frames:
    """The frames in folder `out` (whichever format is there), in order, as a lazy sequence:
    the index is read now, each frame only when indexed or iterated over, so a long run never
    has to fit in memory (`list(read_frames(out))` loads them all). A damaged index raises
    ValueError now, a damaged frame file (truncated, corrupted, a field missing) when it is
    read, naming it."""
    out = Path(out)
    if (out / "series.pvd").exists():
        return Frames(
            [
                lambda p=out / name, t=t: _read_vtu_frame(p, t)
                for t, name in _read_pvd(out / "series.pvd")
            ]
        )
    if (out / H5_INDEX).exists():
        return Frames([read for _, read in _h5_entries(out / H5_INDEX)])
    files = _npz_files(out)
    if files:
        return Frames([lambda p=p: _read_npz_frame(p) for p in files])
    raise FileNotFoundError(f"{out}: no frames (series.pvd, frames.h5 or frame_*.npz)")
