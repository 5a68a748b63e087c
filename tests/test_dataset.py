"""`sloshy dataset`: LagrangeBench data sets from a sweep file (sloshy.dataset)."""

from __future__ import annotations

import csv
import json
import textwrap
import tomllib

import h5py
import numpy as np
import pytest

from sloshy import scenes
from sloshy.cli import main
from sloshy.dataset import assign, make_dataset, plan, split_counts, statistics
from sloshy.sweep import configs

# a small tank with a lid: a wall with a velocity, whose particles stay put (type 2)
SCENE = """
[world]
h = 0.5
domain = [0, 0, 20, 12]

[[box]]
lower = [0, 0]
size = [20, 12]

[[fluid]]
lower = [1, 1]
size = [6, 6]

[[wall]]
points = [[8, 8], [11, 8]]
layers = 1
velocity = [0.5, 0]
"""

SWEEP = """
[sweep]
scene = "s.toml"
steps = 60

[grid]
"world.viscosity" = [0.0, 0.02, 0.04, 0.06, 0.08]

[dataset]
splits = {train = 0.6, valid = 0.2, test = 0.2}
every = 20
"""


def _files(tmp_path, sweep: str = SWEEP):
    (tmp_path / "s.toml").write_text(SCENE)
    p = tmp_path / "d.toml"
    p.write_text(textwrap.dedent(sweep))
    return p


def _lagrangebench_stats(out) -> dict[str, np.ndarray]:
    """The statistics recomputed from the stored positions as LagrangeBench's
    compute_statistics_h5 does (two passes over train, valid and test; fluid only)."""
    trajs = []
    for split in ("train", "valid", "test"):
        with h5py.File(out / f"{split}.h5") as f:
            for g in f.values():
                r = g["position"][:].astype(np.float64)[:, g["particle_type"][:] == 0]
                trajs.append(r)
    vels = [r[1:] - r[:-1] for r in trajs]
    accs = [v[1:] - v[:-1] for v in vels]
    vm = np.stack([v.mean((0, 1)) for v in vels]).mean(0)
    am = np.stack([a.mean((0, 1)) for a in accs]).mean(0)
    vs = np.stack([np.square(v - vm).mean((0, 1)) for v in vels]).mean(0) ** 0.5
    acs = np.stack([np.square(a - am).mean((0, 1)) for a in accs]).mean(0) ** 0.5
    return {"vel_mean": vm, "vel_std": vs, "acc_mean": am, "acc_std": acs}


def test_dataset_round_trip(tmp_path):
    """The data set reads back in LagrangeBench's layout: one group per trajectory, the
    positions of the runs themselves, and metadata whose statistics match a recomputation."""
    sweep = _files(tmp_path)
    out = tmp_path / "ds"
    out.mkdir()
    (out / ".train.x1y2z3.h5").write_bytes(b"left by a generation killed mid-write")
    assert main(["dataset", str(sweep), "--out", str(out), "--workers", "2"]) == 0
    names = sorted(p.name for p in out.iterdir())  # and no temporary files left
    assert names == ["metadata.json", "runs.csv", "test.h5", "train.h5", "valid.h5"]
    meta = json.loads((out / "metadata.json").read_text())
    with (out / "runs.csv").open() as f:
        runs = list(csv.DictReader(f))
    # every run in exactly one split, 3 / 1 / 1 of 5
    assert sorted(r["run"] for r in runs) == ["0", "1", "2", "3", "4"]
    assert sorted(r["split"] for r in runs) == ["test", "train", "train", "train", "valid"]
    assert len({(r["split"], r["trajectory"]) for r in runs}) == 5
    spec = tomllib.loads(SCENE)
    n = 144 + 240 + 6  # fluid (12 x 12), box walls, lid
    for split, count in (("train", 3), ("valid", 1), ("test", 1)):
        with h5py.File(out / f"{split}.h5") as f:
            assert list(f) == [f"{k:05d}" for k in range(count)]
            assert f["00000/position"].shape[0] == meta["sequence_length_train"] + 1
            for key, g in f.items():
                x, ptype = g["position"][:], g["particle_type"][:]
                assert x.shape == (4, n, 2) and x.dtype == np.float32
                assert ptype.shape == (n,) and np.bincount(ptype).tolist() == [144, 240, 6]
                # the trajectory is its run's, frame by frame (float32 of a deterministic run)
                (row,) = [r for r in runs if (r["split"], r["trajectory"]) == (split, key)]
                spec["world"]["viscosity"] = float(row["world.viscosity"])
                w, _ = scenes.build(spec)
                w.skip_preflight()
                for k in range(4):
                    expect = np.concatenate([w.positions, w.boundary_positions])
                    np.testing.assert_array_equal(x[k], expect.astype(np.float32))
                    w.step(20)
                assert np.all(x[:, ptype == 2] == x[0, ptype == 2])  # the lid stays put
                assert np.any(x[-1, ptype == 0] != x[0, ptype == 0])  # the fluid does not
    stats = _lagrangebench_stats(out)
    for name, value in stats.items():
        np.testing.assert_allclose(meta[name], value, rtol=1e-9, atol=0)
    # per stored frame, not per second: the fluid falls, by less than g (20 dt)^2 per frame^2
    assert -9.8 * (20 * 5e-4) ** 2 < meta["acc_mean"][1] < 0 and meta["vel_mean"][1] < 0
    assert meta["dt"] == 5e-4 and meta["write_every"] == 20 and meta["dx"] == 0.5
    assert meta["dim"] == 2 and meta["bounds"] == [[0, 20], [0, 12]]
    assert meta["periodic_boundary_conditions"] == [False, False]
    assert meta["num_particles_max"] == n and meta["sequence_length_test"] == 3
    assert (meta["num_trajs_train"], meta["num_trajs_valid"], meta["num_trajs_test"]) == (3, 1, 1)
    assert meta["default_connectivity_radius"] == 0.72  # 1.45 dx to two digits


def test_a_failed_run_leaves_the_data_set_as_it_was(tmp_path):
    sweep = _files(tmp_path, SWEEP.replace("steps = 60", "steps = 60\nworkers = 1"))
    out, meta, rows = make_dataset(sweep, tmp_path / "ds", processes=False, progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = SWEEP.replace("[dataset]", '[[runs]]\n"world.gravity" = [0, -1e9]\n\n[dataset]')
    with pytest.raises(RuntimeError, match=r"run 5: DivergenceError"):
        make_dataset(_files(tmp_path, bad), out, processes=False, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize(
    ("dataset", "message"),
    [
        ("splits = {train = 0.8, valid = 0.1}",
         r"d\.toml:10: dataset\.splits: the shares must sum to 1, not 0\.9"),
        ("splits = {train = 0.9, test = 0.1}\nevery = 20",
         r"d\.toml:10: dataset\.splits\.test: a share of 0\.1 of 5 run\(s\) is no run"),
        ("splits = {train = 0.8, validation = 0.2}",
         r"dataset\.splits\.validation: unknown split; known: train, valid, test"),
        ("splits = {train = 1.0}\nstride = 5",
         r"d\.toml:11: dataset\.stride: unknown key; known: splits, every"),
        ("splits = {train = 1.0}\nevery = 0", r"dataset\.every: must be a whole number >= 1"),
        ("every = 5", r"dataset\.splits: give the shares"),
        ("splits = {train = 1.0}\nevery = 40", r"2 frame\(s\) per run .* at least 3"),
    ],
)  # fmt: skip
def test_dataset_settings_are_checked_before_any_run(tmp_path, dataset, message):
    text = SWEEP.split("[dataset]")[0] + "[dataset]\n" + dataset + "\n"
    with pytest.raises(scenes.SceneError, match=message):
        plan(_files(tmp_path, text))
    if "stride" in dataset:  # `sloshy sweep` checks the section too
        with pytest.raises(scenes.SceneError, match=message):
            configs(_files(tmp_path, text))


def test_runs_must_share_what_metadata_states_once(tmp_path):
    dts = '"world.dt" = [5e-4, 4e-4, 2.5e-4, 2e-4, 1e-4]\n#'
    text = SWEEP.replace('"world.viscosity" = [', dts)
    message = r"every run needs the same dt \(metadata\.json has one dt\); these runs have 0\.0001"
    with pytest.raises(scenes.SceneError, match=message):
        plan(_files(tmp_path, text))


def test_split_assignment():
    """Deterministic, complete, by largest remainder, and by parameters not position."""
    assert split_counts({"train": 0.8, "valid": 0.1, "test": 0.1}, 10) == {
        "train": 8, "valid": 1, "test": 1,
    }  # fmt: skip
    assert split_counts({"train": 0.5, "valid": 0.25, "test": 0.25}, 3) == {
        "train": 1, "valid": 1, "test": 1,
    }  # fmt: skip
    assert split_counts({"train": 0.7, "test": 0.3}, 10) == {"train": 7, "valid": 0, "test": 3}
    keys = [f"k{i}" for i in range(10)]
    splits = {"train": 0.6, "valid": 0.2, "test": 0.2}
    got = assign(keys, splits)
    assert sorted(got) == ["test"] * 2 + ["train"] * 6 + ["valid"] * 2
    assert dict(zip(keys, got, strict=True)) == dict(
        zip(keys[::-1], assign(keys[::-1], splits), strict=True)
    )
    assert assign(keys, splits, seed=1) != got


def test_statistics_use_the_nearest_periodic_image():
    """A particle crossing a periodic boundary moves by +0.2 a frame, not -9.8."""
    x = np.array([[[9.7, 1.0]], [[9.9, 1.0]], [[0.1, 1.0]], [[0.4, 1.0]]], dtype=np.float32)
    wall = np.zeros((4, 1, 2), np.float32)
    traj = (np.concatenate([x, wall], axis=1), np.array([0, 1]))
    s = statistics(lambda: iter([traj]), np.array([10.0, 10.0]), (True, False))
    vel = np.array([0.2, 0.2, 0.3])  # float32 positions: compare loosely
    np.testing.assert_allclose(s["vel_mean"][0], vel.mean(), rtol=1e-6)
    np.testing.assert_allclose(s["vel_std"][0], vel.std(), rtol=1e-5)
    np.testing.assert_allclose(s["acc_mean"][0], 0.05, rtol=1e-5)
    assert s["vel_std"][1] == 1.0 and s["acc_std"][1] == 1.0  # no motion in y: std set to 1


@pytest.mark.parametrize(
    "extra",
    ["[[outlet]]\nlower = [15, 0]\nupper = [20, 12]\n",
     "[[emitter]]\nstart = [2, 8]\nend = [4, 8]\nvelocity = [0, -1]\n"],
)  # fmt: skip
def test_a_dataset_refuses_a_scene_whose_particles_come_and_go(tmp_path, extra):
    """LagrangeBench's layout is [frames, particles, 2]: an outlet or emitter would change the
    particle count between frames, so the plan says so before any run."""
    sweep = _files(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE + extra)
    with pytest.raises(scenes.SceneError, match=r"run 0: dataset needs a fixed set of particles"):
        plan(sweep)
