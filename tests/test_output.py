"""Frame output (issue 13, item 3): crash-safe HDF5, frames.xdmf for ParaView, h, mass,
kernel and spacing as field data in every format, and a lazy read_frames."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

import sloshy
from sloshy import io, scenes


def _small(**kw) -> sloshy.SphWorld:
    return scenes.dam_break(res_x=12, res_y=10, fluid_width=4, fluid_height=4, **kw)


def _write(out, fmt, n=3, **kw) -> sloshy.SphWorld:
    w = _small(**kw)
    with io.writer(out, fmt) as wr:
        for _ in range(n):
            wr.write(w)
            w.step(10)
    return w


@pytest.mark.parametrize("fmt", io.FORMATS)
@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
def test_frames_carry_h_mass_kernel_spacing(tmp_path, fmt, kernel):
    w = _write(tmp_path, fmt, kernel=kernel, preflight="off")  # h = dx is coarse for wendland
    for f in io.read_frames(tmp_path):
        assert f["h"] == w.h
        assert f["mass"] == w.mass
        assert f["spacing"] == w.spacing
        assert f["kernel"] == kernel == w.kernel
        assert isinstance(f["kernel"], str)


def test_vtu_field_data_is_in_the_file(tmp_path):
    import meshio.vtu

    w = _write(tmp_path, "vtk")
    m = meshio.vtu.read(str(tmp_path / "frame_00002.vtu"))
    assert m.field_data["h"].tolist() == [w.h]
    assert m.field_data["mass"].tolist() == [w.mass]
    assert m.field_data["spacing"].tolist() == [w.spacing]
    assert bytes(m.field_data["kernel"]).decode() == w.kernel
    assert m.field_data["TimeValue"][0] == pytest.approx(io.read_frames(tmp_path)[-1]["time"])


def test_npz_and_hdf5_store_them_as_scalars_and_attributes(tmp_path):
    w = _write(tmp_path / "n", "npz")
    with np.load(tmp_path / "n" / "frame_00000.npz") as z:
        assert z["h"].shape == () and float(z["h"]) == w.h
        assert str(z["kernel"]) == w.kernel
    _write(tmp_path / "h", "hdf5")
    with h5py.File(tmp_path / "h" / "frames.h5", "r") as f:
        g = f["frames/00000"]
        assert g.attrs["h"] == w.h and g.attrs["mass"] == w.mass
        assert g.attrs["spacing"] == w.spacing and g.attrs["kernel"] == w.kernel


def test_hdf5_index_links_every_frame(tmp_path, monkeypatch):
    w = _write(tmp_path, "hdf5")
    monkeypatch.chdir(tmp_path.parent)  # the links are relative to the index, not the cwd
    with h5py.File(tmp_path / "frames.h5", "r") as f:
        assert sorted(f["frames"]) == ["00000", "00001", "00002"]
        assert f["frames/00002/positions"].shape == (w.n_fluid + w.n_boundary, 2)
        assert f["frames/00002/kind"].dtype == np.int8
        assert f["step"][()].tolist() == [0, 10, 20]
        assert f["time"][()].tolist() == [fr["time"] for fr in io.read_frames(tmp_path)]


def test_xdmf_lists_every_frame_with_its_datasets(tmp_path):
    w = _write(tmp_path, "hdf5", n=4)
    n = w.n_fluid + w.n_boundary
    frames = io.read_frames(tmp_path)
    root = ET.parse(tmp_path / "frames.xdmf").getroot()
    assert root.tag == "Xdmf"
    (coll,) = root.findall("./Domain/Grid")
    assert coll.get("GridType") == "Collection" and coll.get("CollectionType") == "Temporal"
    grids = coll.findall("Grid")
    assert len(grids) == len(frames) == 4
    for g, f in zip(grids, frames, strict=True):
        assert float(g.find("Time").get("Value")) == f["time"]
        topo = g.find("Topology")
        assert topo.get("TopologyType") == "Polyvertex" and topo.get("NumberOfElements") == str(n)
        assert g.find("Geometry").get("GeometryType") == "XY"
        names = {a.get("Name") for a in g.findall("Attribute")}
        assert names == {"velocity", "density", "pressure", "kind", "id"}
        info = {i.get("Name"): i.get("Value") for i in g.findall("Information")}
        assert float(info["h"]) == w.h and info["kernel"] == w.kernel
        items = g.findall(".//DataItem")
        assert len(items) == 7  # vertices, positions, 5 fields
        for d in items:
            file, path = d.text.split(":")
            with h5py.File(tmp_path / file, "r") as h:
                shape = tuple(int(s) for s in d.get("Dimensions").split())
                assert h[path].shape == shape
                assert h[path].dtype.itemsize == int(d.get("Precision"))


def test_xdmf_reads_with_meshio(tmp_path):
    """An XDMF reader other than ours (meshio's) finds the particles and the point data."""
    from meshio.xdmf import TimeSeriesReader

    _write(tmp_path, "hdf5", n=3)
    frames = io.read_frames(tmp_path)
    with TimeSeriesReader(tmp_path / "frames.xdmf") as r:
        points, cells = r.read_points_cells()
        np.testing.assert_array_equal(points, frames[0]["positions"])
        assert cells[0].type == "vertex" and len(cells[0].data) == len(points)
        assert r.num_steps == 3
        for k in range(3):
            t, pd, _ = r.read_data(k)
            assert t == frames[k]["time"]
            np.testing.assert_array_equal(pd["velocity"], frames[k]["velocities"])
            np.testing.assert_array_equal(pd["pressure"], frames[k]["pressure"])
            assert pd["kind"].dtype == np.int8


@pytest.mark.parametrize("fmt", io.FORMATS)
def test_read_frames_is_lazy(tmp_path, fmt, monkeypatch):
    _write(tmp_path, fmt, n=4)
    reads = []
    for name in ("_read_vtu_frame", "_read_npz_frame", "_read_h5_group"):
        real = getattr(io, name)
        monkeypatch.setattr(
            io, name, lambda *a, _real=real: reads.append(a) or _real(*a), raising=True
        )
    frames = io.read_frames(tmp_path)
    assert isinstance(frames, io.Frames)
    assert len(frames) == 4 and reads == []
    assert frames[-1]["step"] == 30 and len(reads) == 1
    assert [f["step"] for f in frames[1:3]] == [10, 20] and len(reads) == 3
    it = iter(frames)
    assert next(it)["step"] == 0 and len(reads) == 4  # one frame at a time
    with pytest.raises(IndexError):
        frames[4]


_KILLED_WRITER = """
import sys
from sloshy import io, scenes
w = scenes.dam_break(res_x=12, res_y=10, fluid_width=4, fluid_height=4)
wr = io.writer(sys.argv[1], "hdf5")
while True:
    wr.write(w)
    print(len(wr.frames), flush=True)
    w.step(1)
"""


def test_hdf5_killed_writer_leaves_a_complete_index(tmp_path):
    out = tmp_path / "out"
    for delay in (0.0, 0.003, 0.011):  # stop it at different points of a frame
        proc = subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(_KILLED_WRITER), str(out)],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            for _ in range(5):  # at least 5 frames, then kill it somewhere in the next one
                assert proc.stdout.readline()
            time.sleep(delay)
        finally:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            proc.stdout.close()
        frames = io.read_frames(out)
        assert len(frames) >= 5
        steps = [f["step"] for f in frames]
        assert steps == list(range(len(frames)))  # every listed frame is complete and reads
        with h5py.File(out / "frames.h5", "r") as f:
            assert f["step"][()].tolist() == steps
        grids = ET.parse(out / "frames.xdmf").getroot().findall("./Domain/Grid/Grid")
        assert len(frames) - 1 <= len(grids) <= len(frames)  # at most one frame behind
        # and a resumed writer continues the series from there
        with io.writer(out, "hdf5", append=True) as wr:
            assert wr.frames[-1][1] == steps[-1]
    # a new series removes everything, the temporary files of the killed writers too
    io.writer(out, "hdf5").close()
    assert list(out.iterdir()) == []


def test_hdf5_exception_between_frames_keeps_the_frames(tmp_path):
    w = _small()
    with pytest.raises(RuntimeError), io.writer(tmp_path, "hdf5") as wr:
        for k in range(3):
            wr.write(w)
            w.step(5)
            if k == 1:
                raise RuntimeError("interrupted")
    assert [f["step"] for f in io.read_frames(tmp_path)] == [0, 5]


def test_hdf5_append_drops_later_frames_and_their_files(tmp_path):
    _write(tmp_path, "hdf5", n=4)
    t1 = io.read_frames(tmp_path)[1]["time"]
    with io.writer(tmp_path, "hdf5", append=True, after=t1) as wr:
        assert [s for _, s in wr.frames] == [0, 10]
    assert sorted(p.name for p in (tmp_path / "frames.h5.d").iterdir()) == [
        "frame_00000.h5",
        "frame_00001.h5",
    ]
    assert len(ET.parse(tmp_path / "frames.xdmf").getroot().findall("./Domain/Grid/Grid")) == 2
    # a new series replaces the whole layout
    io.writer(tmp_path, "npz").close()
    assert not any(p.name.startswith("frames.") for p in tmp_path.iterdir())


def test_hdf5_older_one_file_layout_reads_and_resumes(tmp_path):
    w = _small()
    f0 = io.frame_arrays(w)
    with h5py.File(tmp_path / "frames.h5", "w") as h:  # the layout of earlier versions
        for k in range(2):
            g = h.create_group(f"frames/{k:05d}")
            for name in io.FIELDS:
                g.create_dataset(name, data=f0[name])
            g.attrs["time"] = 0.1 * k
            g.attrs["step"] = 10 * k
    assert [f["step"] for f in io.read_frames(tmp_path)] == [0, 10]
    with io.writer(tmp_path, "hdf5", append=True) as wr:
        wr.write(w)
    frames = io.read_frames(tmp_path)
    assert [f["step"] for f in frames] == [0, 10, 0]
    np.testing.assert_array_equal(frames[1]["positions"], f0["positions"])
    assert (tmp_path / "frames.h5.d" / "frame_00001.h5").is_file()
