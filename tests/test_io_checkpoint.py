"""Frames (VTK via meshio, npz, HDF5), checkpoints with bitwise resume, pickling, plot()."""

from __future__ import annotations

import copy
import functools
import json
import pickle
import re
import struct
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sloshy
from conftest import examples
from sloshy import checkpoint, io, scenes


def _small(**kw) -> sloshy.SphWorld:
    return scenes.dam_break(res_x=12, res_y=10, fluid_width=4, fluid_height=4, **kw)


@pytest.mark.parametrize("fmt", io.FORMATS)
def test_frames_round_trip(tmp_path, fmt):
    w = _small()
    with io.writer(tmp_path, fmt) as wr:
        wr.write(w)
        w.step(50)
        wr.write(w)
    frames = io.read_frames(tmp_path)
    assert len(frames) == 2
    f = frames[1]
    nf = w.n_fluid
    assert f["time"] == pytest.approx(w.time)
    assert f["kind"].dtype == np.int8  # one type in every format (the docs say so)
    np.testing.assert_array_equal(f["kind"][:nf], 0)
    np.testing.assert_array_equal(f["kind"][nf:], 1)
    np.testing.assert_allclose(f["positions"][:nf], w.positions)
    np.testing.assert_allclose(f["positions"][nf:], w.boundary_positions)
    np.testing.assert_allclose(f["velocities"][:nf], w.velocities)
    np.testing.assert_allclose(f["density"][:nf], w.densities)
    np.testing.assert_allclose(f["pressure"][:nf], w.pressures)


def test_vtk_frames_are_what_paraview_reads(tmp_path):
    import meshio

    w = _small()
    with io.writer(tmp_path, "vtk") as wr:
        for _ in range(3):
            wr.write(w)
            w.step(10)
    root = ET.parse(tmp_path / "series.pvd").getroot()
    assert root.get("type") == "Collection"
    files = [d.get("file") for d in root.iter("DataSet")]
    assert files == ["frame_00000.vtu", "frame_00001.vtu", "frame_00002.vtu"]
    m = meshio.read(tmp_path / files[-1])
    assert m.points.shape == (w.n_fluid + w.n_boundary, 3)
    assert m.cells[0].type == "vertex"
    assert set(m.point_data) == {"velocity", "density", "pressure", "kind", "id", "time", "step"}
    assert m.point_data["kind"].dtype == np.int8  # as in npz and HDF5 frames
    tag = re.search(rb'<DataArray[^>]*Name="kind"[^>]*>', (tmp_path / files[-1]).read_bytes())
    assert tag is not None and b'type="Int8"' in tag.group(0)
    assert (m.point_data["time"] == 0.01).all()  # the frame's own time: 20 steps of 5e-4
    assert (m.point_data["step"] == 20).all()
    assert (tmp_path / files[-1]).stat().st_mode & 0o044  # readable by others, like any file
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def _state(w):
    return w.positions, w.velocities, w.densities, w.pressures, w.boundary_positions


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"precision": "f32"},
        # without neighbour lists: every step sorts the particles from their positions
        {"wall_model": "adami", "neighbor_lists": False},
        # the solvers that carry state between steps: delta-SPH's densities, DFSPH's
        # warm-start stiffness
        {"solver": "delta_sph", "dt": 2.5e-4},
        {"solver": "dfsph", "time_step": "adaptive", "dt": 0.01, "kernel": "quintic_spline"},
    ],
)
def test_resumed_run_is_bitwise_identical(tmp_path, kw):
    a = _small(**kw)
    a.step(300)
    b = _small(**kw)
    b.step(150)
    path = b.save(tmp_path / "ck.npz")
    c = sloshy.SphWorld.load(path)
    assert (c.steps, c.time) == (b.steps, b.time)
    # saved again before it steps: what it was loaded with is what it saves
    c = sloshy.SphWorld.load(c.save(tmp_path / "again.npz"))
    c.step(150)
    for x, y in zip(_state(a), _state(c), strict=True):
        np.testing.assert_array_equal(x, y)
    assert c.parameters() == a.parameters()


def test_neighbour_state_is_where_the_lists_were_built():
    # the default dam break at the seed's sound speed: the lists of step 1 are still in use at
    # step 150 (particles move less than half the skin), so the checkpoint's build positions
    # are not the current ones, and only they let the resumed run list the same pairs
    a = _small()
    assert a.neighbor_state() is None  # not built before the first step
    a.step(150)
    build = a.neighbor_state()
    assert build.shape == (a.n_fluid, 2) and a.neighbor_builds >= 1
    assert not np.array_equal(build, a.positions)
    # rejected input names the argument and changes nothing
    for bad in (np.zeros((3, 2)), np.full((a.n_fluid, 2), np.nan)):
        with pytest.raises(ValueError, match="^state: "):
            a.set_neighbor_state(bad)
    np.testing.assert_array_equal(a.neighbor_state(), build)
    cells = _small(neighbor_lists=False)
    cells.step(5)
    assert cells.neighbor_state() is None and cells.neighbor_builds == 0
    with pytest.raises(ValueError, match="^state: .*neighbor_lists"):
        cells.set_neighbor_state(cells.positions)


@pytest.mark.parametrize(
    ("kw", "fields"),
    [
        ({}, set()),
        ({"solver": "delta_sph", "dt": 2.5e-4}, {"densities"}),
        ({"solver": "dfsph", "time_step": "adaptive", "dt": 0.01}, {"stiffness"}),
    ],
)
def test_solver_state_is_one_value_that_round_trips(kw, fields):
    a = _small(**kw)
    a.step(60)
    state = a.solver_state()
    assert set(state) == fields
    for v in state.values():
        assert v.shape == (a.n_fluid,) and np.isfinite(v).all()

    def rebuilt(with_state: bool) -> sloshy.SphWorld:
        w = sloshy.SphWorld(**a.parameters())
        w.add_boundary(a.boundary_positions)
        w.add_fluid(a.positions, a.velocities)
        # where a's neighbour lists were built: both rebuilt worlds list what a lists
        w.set_neighbor_state(a.neighbor_state())
        if with_state:
            w.set_solver_state(state)
        w.set_clock(*a.clock)
        return w

    b, c = rebuilt(True), rebuilt(False)
    a.step(40)
    b.step(40)
    c.step(40)
    for x, y in zip(_state(a), _state(b), strict=True):
        np.testing.assert_array_equal(x, y)
    # the state is what makes the difference (wcsph carries none)
    assert np.array_equal(a.positions, c.positions) == (not fields)
    # fields it does not carry, or the wrong length, are refused and change nothing
    before = b.solver_state()
    with pytest.raises(ValueError, match="^state: "):
        b.set_solver_state({"nonsense": np.zeros(b.n_fluid)})
    if fields:
        (name,) = fields
        with pytest.raises(ValueError, match="^state: "):
            b.set_solver_state({name: np.ones(3)})
    for k, v in before.items():
        np.testing.assert_array_equal(v, b.solver_state()[k])


def test_checkpoints_of_the_earlier_layout_still_load(tmp_path):
    # before solver_state(), checkpoints stored delta-SPH's densities as "densities"
    a = _small(solver="delta_sph", dt=2.5e-4)
    a.step(100)
    s = checkpoint.state(a)
    s["densities"] = s.pop("solver.densities")
    b = checkpoint.from_state(s)
    a.step(50)
    b.step(50)
    for x, y in zip(_state(a), _state(b), strict=True):
        np.testing.assert_array_equal(x, y)


def test_resume_with_moving_walls_periodic_and_shifting(tmp_path):
    def build():
        w = sloshy.SphWorld(h=0.13, spacing=0.1, gravity=(0, 0), sound_speed=10.0, viscosity=1.0,
                            dt=1e-3, rest_density=1.0, domain=(0, -0.3, 1.0, 1.3),
                            periodic=(True, False), wall_model="adami", particle_shifting=5.0,
                            clamp_pressure=False)  # fmt: skip
        xs = (np.arange(10) + 0.5) * 0.1
        w.add_boundary(np.stack(np.meshgrid(xs, [-0.05, -0.15, -0.25]), -1).reshape(-1, 2))
        top = np.stack(np.meshgrid(xs, [1.05, 1.15, 1.25]), -1).reshape(-1, 2)
        w.add_boundary(top, velocity=(1.0, 0.0), moving=True)
        w.add_fluid(np.stack(np.meshgrid(xs, (np.arange(10) + 0.5) * 0.1), -1).reshape(-1, 2))
        return w

    a = build()
    a.step(80)
    b = build()
    b.step(40)
    c = pickle.loads(pickle.dumps(b))
    d = copy.deepcopy(b)
    c.step(40)
    d.step(40)
    for x, y, z in zip(_state(a), _state(c), _state(d), strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    np.testing.assert_array_equal(a.boundary_moving, c.boundary_moving)


def test_interrupted_checkpoint_write_keeps_the_old_one(tmp_path, monkeypatch):
    w = _small()
    path = w.save(tmp_path / "ck.npz")
    good = path.read_bytes()
    w.step(20)

    def broken(file, **arrays):
        with open(file, "wb") as f:
            f.write(b"half a checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(KeyboardInterrupt):
        w.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == good
    assert [p.name for p in tmp_path.iterdir()] == ["ck.npz"]
    assert sloshy.SphWorld.load(path).steps == 0


def test_plot_draws_fluid_and_walls():
    import matplotlib

    matplotlib.use("Agg")
    w = _small()
    ax = w.plot(color="pressure")
    assert len(ax.collections) == 2  # walls, fluid
    with pytest.raises(ValueError, match="color"):
        w.plot(color="vorticity")
    matplotlib.pyplot.close("all")


def test_plot_colour_scale_is_robust_and_can_be_set():
    """A few extreme particles do not set the colour scale (1st to 99th percentile of the
    fluid, as render uses); vmin and vmax set it."""
    import matplotlib

    matplotlib.use("Agg")
    from sloshy.plotting import color_limits

    values = np.linspace(0.0, 1.0, 1000)
    values[:3] = [-1e9, 5e9, 1e12]  # spikes, as a splash or a squeezed particle gives
    lo, hi = color_limits(values, "pressure")
    assert 0.0 <= lo < 0.02 and 0.98 < hi <= 1.0
    assert color_limits(values, "speed")[0] == 0.0
    w = scenes.dam_break()
    w.step(200)  # the column starts to fall: a few particles at the wall carry the peaks
    fluid_art = w.plot(color="pressure").collections[1]
    p = w.pressures
    lo, hi = fluid_art.get_clim()
    assert (lo, hi) == pytest.approx(tuple(np.percentile(p, [1, 99]))) and hi < p.max()
    assert w.plot(color="pressure", vmin=0.0, vmax=1e4).collections[1].get_clim() == (0.0, 1e4)
    assert w.plot(color="density", vmax=2000.0).collections[1].get_clim()[1] == 2000.0
    with pytest.raises(ValueError, match="vmin, vmax"):
        w.plot(vmin=2.0, vmax=1.0)
    matplotlib.pyplot.close("all")


@functools.cache
def _checkpoint() -> tuple[bytes, dict]:
    """A real checkpoint (a dam break 40 steps in) as bytes, and the state it holds."""
    w = _small()
    w.step(40)
    with tempfile.TemporaryDirectory() as d:
        data = w.save(Path(d) / "ck.npz").read_bytes()
    return data, {"positions": w.positions, "velocities": w.velocities, "clock": w.clock,
                  "parameters": w.parameters()}  # fmt: skip


def _member_data(data: bytes) -> dict[str, tuple[int, int]]:
    """Where each member's data lies in the zip `data`: name -> (start, end)."""
    with zipfile.ZipFile(BytesIO(data)) as zf:
        spans = {}
        for info in zf.infolist():
            name_len, extra_len = struct.unpack("<HH", data[info.header_offset + 26 :][:4])
            start = info.header_offset + 30 + name_len + extra_len
            spans[info.filename] = (start, start + info.compress_size)
    return spans


def _damaged_variants() -> list[tuple[str, bytes]]:
    data, _ = _checkpoint()
    n = len(data)
    out = [(f"truncated to {k} bytes", data[:k])
           for k in (0, 1, 4, 30, 100, n // 4, n // 2, n - 200, n - 22, n - 1)]  # fmt: skip
    for name, (start, end) in _member_data(data).items():
        for at in (start, (start + end) // 2, end - 1):
            flipped = bytearray(data)
            flipped[at] ^= 0x5A
            out.append((f"byte {at} of {name} flipped", bytes(flipped)))
    out.append(("zeros", bytes(n)))
    out.append(("not a zip", b"sloshy checkpoint\n" * 50))
    return out


def test_damaged_checkpoints_raise_value_error_naming_the_file(tmp_path):
    """Truncated at 10 lengths, a byte flipped at the start, middle and end of every member's
    data (each member is checked against its CRC-32), zeros, text: every load is a ValueError
    that names the file, never zipfile's or numpy's own exceptions."""
    variants = _damaged_variants()
    assert len(variants) >= 20
    for k, (what, data) in enumerate(variants):
        path = tmp_path / f"ck{k}.npz"
        path.write_bytes(data)
        with pytest.raises(ValueError, match=re.escape(str(path)) + ": damaged checkpoint"):
            sloshy.SphWorld.load(path)
        assert what  # (named for the failure report)
    with pytest.raises(FileNotFoundError):
        sloshy.SphWorld.load(tmp_path / "no-such.npz")


@settings(max_examples=examples(150))
@given(where=st.floats(0.0, 1.0, exclude_max=True), mask=st.integers(1, 255))
def test_a_flipped_byte_anywhere_is_refused_or_harmless(where, mask):
    """A byte flipped anywhere, zip headers included: the load either raises ValueError naming
    the file or (a timestamp, a file attribute) gives back exactly the saved world."""
    data, saved = _checkpoint()
    flipped = bytearray(data)
    flipped[int(where * len(data))] ^= mask
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "ck.npz"
        path.write_bytes(bytes(flipped))
        try:
            w = sloshy.SphWorld.load(path)
        except ValueError as e:
            assert str(e).startswith(f"{path}: ")
            return
    np.testing.assert_array_equal(w.positions, saved["positions"])
    np.testing.assert_array_equal(w.velocities, saved["velocities"])
    assert w.clock == saved["clock"] and w.parameters() == saved["parameters"]


def _with_meta(path: Path, out: Path, **changes) -> Path:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta"))) | changes
    np.savez(out, meta=json.dumps(meta), **arrays)
    return out


def test_checkpoint_of_another_version_is_checked(tmp_path):
    w = _small()
    w.step(30)
    path = w.save(tmp_path / "ck.npz")
    # a later version in a format this one cannot read: refused, naming both versions
    newer = _with_meta(path, tmp_path / "newer.npz", version="9.9.9", format=4)
    with pytest.raises(ValueError, match=re.escape(f"{newer}: written by sloshy 9.9.9 in "
                       "checkpoint format 4; this sloshy " + sloshy.__version__)):  # fmt: skip
        sloshy.SphWorld.load(newer)
    # another version in a format this one reads (format 1: before the motion laws, whose
    # checkpoints hold the same state for a world without them): loaded, continues bitwise
    older = sloshy.SphWorld.load(
        _with_meta(path, tmp_path / "older.npz", version="0.0.1", format=1)
    )
    same = sloshy.SphWorld.load(path)
    older.step(10)
    same.step(10)
    np.testing.assert_array_equal(older.positions, same.positions)
    # no version or format at all: not a checkpoint
    foreign = _with_meta(path, tmp_path / "foreign.npz", version=None, format=None)
    with pytest.raises(ValueError, match="not a sloshy checkpoint"):
        sloshy.SphWorld.load(foreign)


@pytest.mark.parametrize(("fmt", "victim"), [("npz", "frame_00001.npz"),
    ("vtk", "frame_00001.vtu"), ("vtk", "series.pvd"), ("hdf5", "frames.h5"),
    ("hdf5", "frames.h5.d/frame_00001.h5")])  # fmt: skip
def test_damaged_frames_raise_value_error_naming_the_file(tmp_path, fmt, victim):
    w = _small()
    with io.writer(tmp_path, fmt) as wr:
        wr.write(w)
        w.step(10)
        wr.write(w)
    path = tmp_path / victim
    data = path.read_bytes()
    for damaged in (data[: len(data) // 2], data[:-7], b""):
        path.write_bytes(damaged)
        with pytest.raises(ValueError, match=re.escape(str(path)) + ": damaged"):
            list(io.read_frames(tmp_path))  # lazy: a frame file is read when iterated over
        # and a run resuming into that folder says the same, rather than append to it
        with pytest.raises(ValueError, match=re.escape(str(path)) + ": damaged"):
            io.writer(tmp_path, fmt, append=True)
