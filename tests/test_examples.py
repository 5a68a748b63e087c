"""The examples in examples/*.py: each runs (its short run), writes its picture and prints
numbers that are finite and physically plausible; each is shown in the docs with its picture;
and the README's example runs."""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path
from types import ModuleType

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
PNG = b"\x89PNG\r\n\x1a\n"


def load(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def check_dam_break(r: dict) -> None:
    assert r["time"] == pytest.approx(0.1)
    assert 1.0 < r["front"] < 1.1  # the front has started to move, 0.1 s in
    assert r["max_density_error"] < 0.01
    assert abs(r["mass_change"]) < 1e-12  # every particle keeps its mass


def check_tank_at_rest(r: dict) -> None:
    for start in ("hydrostatic", "lattice"):
        assert r[f"{start}_pressure_error"] < 0.05  # of rho0 g H
        assert r[f"{start}_surface"] == pytest.approx(9.0, abs=0.05)
        assert r[f"{start}_kinetic_energy"] < 100.0  # J/m: at rest (176 t of water per m)


def check_channel_flow(r: dict) -> None:
    assert r["max_error"] < 0.01  # of the steady centre speed 1
    assert r["centre_speed"] == pytest.approx(r["centre_speed_reference"], rel=0.02)


def check_moving_wall(r: dict) -> None:
    # the paddle follows its sine law to round-off
    assert r["paddle_displacement"] == pytest.approx(r["paddle_expected"], rel=0, abs=1e-12)
    assert 0.0 < r["wave_height_theory"] < 0.5


def check_sweep(r: dict) -> None:
    assert r["runs"] == 4
    assert Path(r["table"]).read_text().count("\n") == 5  # the header and a row per run
    assert 16.5 < r["front_min"] <= r["front_max"] < 19.0  # the column's edge at 17, 0.05 s in
    assert r["max_density_error"] < 0.01


def check_probe(r: dict) -> None:
    # under the column: of the order of its hydrostatic pressure (the first 0.2 s carry
    # the start-up sound waves), and no gauge reached yet
    assert 0.25 < r["pressure_at_5"] / r["hydrostatic_at_5"] < 1.5
    assert r["max_gauge_speed"] == 0.0


def check_dataset(r: dict) -> None:
    folder = Path(r["dataset"])
    meta = json.loads((folder / "metadata.json").read_text())
    assert (folder / "runs.csv").read_text().count("\n") == r["runs"] + 1  # a header, a row each
    assert r["runs"] == 4 and (r["train"], r["valid"], r["test"]) == (2, 1, 1)
    assert r["frames"] == meta["sequence_length_train"] + 1 == 4  # 60 steps, every 20
    assert meta["dt"] == 5e-4 and meta["write_every"] == 20 and meta["dx"] == 0.5
    assert meta["default_connectivity_radius"] == pytest.approx(1.45 * meta["dx"], abs=0.01)
    lower, upper = np.array(meta["bounds"]).T
    sizes = []
    for split in ("train", "valid", "test"):
        with h5py.File(folder / f"{split}.h5", "r") as f:
            assert sorted(f) == [f"{k:05d}" for k in range(int(r[split]))]
            assert meta[f"num_trajs_{split}"] == r[split]
            for g in f.values():
                x, kind = g["position"][:], g["particle_type"][:]
                assert x.dtype == np.float32 and kind.dtype == np.int32
                assert x.shape == (r["frames"], len(kind), 2)
                assert set(np.unique(kind)) == {0, 1}  # fluid and (fixed) walls
                assert ((x >= lower) & (x <= upper)).all()  # inside the tank
                sizes.append(len(kind))
    assert max(sizes) == meta["num_particles_max"]
    for key in ("vel_mean", "vel_std", "acc_mean", "acc_std"):
        assert len(meta[key]) == 2 and all(map(math.isfinite, meta[key])), key
    # 0.03 s from rest: about g t per frame of 0.01 s, a few mm; not the std of 1 for none
    assert 1e-4 < min(meta["vel_std"]) and max(meta["vel_std"]) < 1e-2


CHECKS = {
    "dam_break": check_dam_break,
    "tank_at_rest": check_tank_at_rest,
    "channel_flow": check_channel_flow,
    "moving_wall": check_moving_wall,
    "sweep": check_sweep,
    "probe": check_probe,
    "dataset": check_dataset,
}


def test_every_example_is_checked() -> None:
    assert sorted(p.stem for p in EXAMPLES) == sorted(CHECKS)


# a Dask cluster elsewhere on the machine may hold the dashboard's port: not the example's fault
@pytest.mark.filterwarnings("ignore:Port .* is already in use:UserWarning")
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example(path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = load(path).main(["--quick", "--out", str(tmp_path)])
    picture = Path(result["picture"])
    assert picture == tmp_path / f"{path.stem}.png"
    assert picture.read_bytes()[:8] == PNG and picture.stat().st_size > 10_000
    numbers = {k: v for k, v in result.items() if isinstance(v, float)}
    assert numbers and all(math.isfinite(v) for v in numbers.values()), numbers
    assert capsys.readouterr().out.strip()  # it says what it found
    CHECKS[path.stem](result)


def test_examples_are_in_the_docs() -> None:
    """Each example's source and picture are on the examples page, and its picture is checked
    in (from the full run)."""
    page = (ROOT / "docs" / "examples.md").read_text()
    for path in EXAMPLES:
        assert f'--8<-- "examples/{path.name}"' in page, path.name
        assert f"(img/{path.stem}.png)" in page, path.stem
        assert (ROOT / "docs" / "img" / f"{path.stem}.png").read_bytes()[:8] == PNG


def test_readme_example(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
