"""Frame output: a series of snapshots of a world, for ParaView (VTK + .pvd), NumPy (.npz) or
HDF5 (h5py), and reading them back.

Every frame holds all particles, fluid first, then walls, with positions, velocities, density,
pressure (float64), particle kind (int8 in every format: 0 fluid, 1 wall), the simulated time
and the step. Frames are written atomically (a temporary file renamed into place), and the .pvd
index is rewritten after every frame, so an interrupted run leaves complete, readable output.
A frame file that is truncated or corrupted raises ValueError naming the file and the problem.

    writer = sloshy.io.writer("out/", "vtk")   # replaces the frames in out/
    writer.write(world)          # one frame
    writer.close()
    sloshy.io.writer("out/", "vtk", append=True)   # continues the series there
    frames = sloshy.io.read_frames("out/")   # list of dicts, any of the formats
"""

from __future__ import annotations

import abc
import os
import re
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ._core import SphWorld

FORMATS = ("vtk", "npz", "hdf5")
FLUID, WALL = 0, 1
#: The dtype of `kind` in frames of every format.
KIND_DTYPE = np.int8
#: The per-particle fields of a frame.
FIELDS = ("positions", "velocities", "density", "pressure", "kind")


def frame_arrays(world: SphWorld) -> dict[str, Any]:
    """The frame of `world` now: every particle, fluid rows first, then walls."""
    nf, nb = world.n_fluid, world.n_boundary
    return {
        "positions": np.vstack([world.positions, world.boundary_positions]).reshape(-1, 2),
        "velocities": np.vstack([world.velocities, world.boundary_velocities]).reshape(-1, 2),
        "density": np.concatenate([world.densities, world.boundary_densities]),
        "pressure": np.concatenate([world.pressures, world.boundary_pressures]),
        "kind": np.concatenate([np.full(nf, FLUID, KIND_DTYPE), np.full(nb, WALL, KIND_DTYPE)]),
        "time": float(world.time),
        "step": int(world.steps),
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


def _checked_frame(f: dict[str, Any], path: Path) -> dict[str, Any]:
    """Frame `f` read from `path`, with every field present and of consistent shape."""
    missing = [k for k in (*FIELDS, "time", "step") if k not in f]
    if missing:
        raise damaged(path, "frame", f"no {', '.join(missing)}")
    n = len(f["kind"])
    for k in FIELDS:
        shape = (n, 2) if k in ("positions", "velocities") else (n,)
        if np.shape(f[k]) != shape:
            raise damaged(path, "frame", f"{k} has shape {np.shape(f[k])}, expected {shape}")
    try:
        time, step = float(np.asarray(f["time"]).ravel()[0]), int(np.asarray(f["step"]).ravel()[0])
    except (IndexError, TypeError, ValueError) as e:
        raise damaged(path, "frame", f"time or step unreadable: {e}") from None
    return f | {"kind": np.asarray(f["kind"]).astype(KIND_DTYPE), "time": time, "step": step}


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
            "step": pd["step"][:1] if "step" in pd and len(pd["step"]) else -1,
        }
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


def _clear(out: Path) -> None:
    """Removes the frame output of any format from folder `out` (nothing else)."""
    for p in out.iterdir():
        if _FRAME_FILE.fullmatch(p.name) or p.name in ("series.pvd", "frames.h5"):
            p.unlink()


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
                # meshio's .vtu writer drops field data, so the frame's time and step travel
                # as constant point arrays (zlib makes them nearly free); ParaView also gets
                # the time from series.pvd
                "time": np.full(n, f["time"]),
                "step": np.full(n, f["step"], np.int64),
            },
        )
        path = self.out / f"frame_{k:05d}.vtu"
        _atomic_write(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu", binary=True))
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
    """frames.h5 (h5py): group /frames/00000, ... with one dataset per field and the time as
    an attribute; the file is flushed after every frame."""

    def __init__(self, out: str | Path, append: bool = False, after: float | None = None):
        import h5py

        self._h5py = h5py
        self.file = None
        super().__init__(out, append, after)
        self.path = self.out / "frames.h5"
        if self.file is None:
            self.file = h5py.File(self.path, "w")
            self.group = self.file.create_group("frames")

    def _open_existing(self, after: float | None) -> None:
        path = self.out / "frames.h5"
        if not path.exists():
            return
        try:
            if not self._h5py.is_hdf5(path):  # h5py's "a" mode would write over it
                raise OSError("not an HDF5 file")
            self.file = self._h5py.File(path, "r+")
            self.group = self.file.require_group("frames")
            for name, g in sorted(self.group.items()):
                t = float(g.attrs["time"])
                if _later(t, after):
                    del self.group[name]
                else:
                    self.frames.append((t, int(g.attrs["step"])))
        except _PATH_ERRORS:
            raise
        except Exception as e:  # h5py's errors of a damaged file
            raise damaged(path, "HDF5 frame file", e) from None

    def _write(self, f: dict[str, Any], k: int) -> Path:
        g = self.group.create_group(f"{k:05d}")
        for name in ("positions", "velocities", "density", "pressure", "kind"):
            g.create_dataset(name, data=f[name], compression="gzip", compression_opts=1)
        g.attrs["time"] = f["time"]
        g.attrs["step"] = f["step"]
        self.file.flush()
        return self.path

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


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


def _read_h5(path: Path) -> list[dict[str, Any]]:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            frames = [
                ({k: g[k][()] for k in g} | {"time": g.attrs["time"], "step": g.attrs["step"]})
                for _, g in sorted(f["frames"].items())
            ]
    except _PATH_ERRORS:
        raise
    except Exception as e:  # h5py's errors of a damaged file, a missing group or attribute
        raise damaged(path, "HDF5 frame file", e) from None
    return [_checked_frame(f, path) for f in frames]


def read_frames(out: str | Path) -> list[dict[str, Any]]:
    """The frames in folder `out` (whichever format is there), in order. A damaged frame file
    (truncated, corrupted, a field missing) raises ValueError naming it."""
    out = Path(out)
    if (out / "series.pvd").exists():
        return [_read_vtu_frame(out / name, t) for t, name in _read_pvd(out / "series.pvd")]
    if (out / "frames.h5").exists():
        return _read_h5(out / "frames.h5")
    files = _npz_files(out)
    if files:
        return [_read_npz_frame(p) for p in files]
    raise FileNotFoundError(f"{out}: no frames (series.pvd, frames.h5 or frame_*.npz)")
