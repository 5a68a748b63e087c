"""The wheel for other machines (scripts/build_wheel.sh): a manylinux2014 abi3 wheel and an sdist.

The fast test checks that the build settings agree; the slow one (`pytest -m slow`, a release
build of about 2 minutes on 2 cores from clean) builds the wheel and the sdist, installs the
wheel into a fresh virtual environment outside the source tree and runs the default scene there.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GLIBC_MAX = (2, 17)  # manylinux2014 = manylinux_2_17: glibc 2.17's symbols at most


def test_build_settings_give_a_manylinux2014_abi3_wheel():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    maturin = pyproject["tool"]["maturin"]
    assert maturin["compatibility"] == "manylinux2014"
    # abi3-py311 makes the cp311-abi3 tag; its floor is the package's Python floor
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())
    assert "abi3-py311" in cargo["dependencies"]["pyo3"]["features"]
    assert pyproject["project"]["requires-python"] == ">=3.11"
    # the script links with zig and asks for the same tag, checked, not repaired
    script = (ROOT / "scripts" / "build_wheel.sh").read_text()
    build = re.search(r"maturin build (.*?)--out dist", script, re.S)
    assert build is not None
    flags = build.group(1).split()
    assert "--zig" in flags
    assert flags[flags.index("--compatibility") + 1] == maturin["compatibility"]
    assert flags[flags.index("--auditwheel") + 1] == "check"
    assert "maturin sdist --out dist" in script


def clean_env() -> dict[str, str]:
    """This environment without what would point a child Python at the source tree."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return env | {"PIP_DISABLE_PIP_VERSION_CHECK": "1", "MPLBACKEND": "Agg"}


def glibc_versions(library: bytes) -> set[tuple[int, ...]]:
    """The GLIBC_x.y symbol versions a shared library names (its .dynstr holds them)."""
    return {tuple(map(int, v.split(b"."))) for v in re.findall(rb"GLIBC_(\d+(?:\.\d+)+)", library)}


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_source_tree(tmp_path):
    build = subprocess.run(
        ["bash", str(ROOT / "scripts" / "build_wheel.sh")],
        capture_output=True, text=True, timeout=1800, env=clean_env(),
    )  # fmt: skip
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    wheels = sorted((ROOT / "dist").glob("sloshy-*.whl"))
    sdists = sorted((ROOT / "dist").glob("sloshy-*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, (wheels, sdists)
    wheel, sdist = wheels[0], sdists[0]

    # name-version-python-abi-platform.whl: one abi3 build for CPython >= 3.11, manylinux
    _, version, python_tag, abi_tag, platform = wheel.stem.split("-")
    assert (python_tag, abi_tag) == ("cp311", "abi3")
    assert set(platform.split(".")) == {"manylinux2014_x86_64", "manylinux_2_17_x86_64"}
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta = z.read(f"sloshy-{version}.dist-info/WHEEL").decode()
        core = z.read("sloshy/_core.abi3.so")
    tags = re.findall(r"^Tag: (\S+)$", meta, re.M)
    assert sorted(tags) == [f"cp311-abi3-{p}" for p in sorted(platform.split("."))]
    assert max(glibc_versions(core)) <= GLIBC_MAX, sorted(glibc_versions(core))
    for part in ("py.typed", "_core.pyi", "scene_files/obstacle.toml"):
        assert f"sloshy/{part}" in names
    with tarfile.open(sdist) as t:
        top = f"sloshy-{version}"
        members = set(t.getnames())
    for part in ("pyproject.toml", "Cargo.toml", "Cargo.lock", "PKG-INFO", "src/lib.rs"):
        assert f"{top}/{part}" in members
    assert f"{top}/python/sloshy/__init__.py" in members

    # a fresh environment, run from a folder outside the source tree: pip takes the wheel
    # only if its tags fit this machine, and the dependencies come from the package index
    venv, work = tmp_path / "venv", tmp_path / "work"
    work.mkdir()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    install = subprocess.run(
        [str(py), "-m", "pip", "install", "--quiet", "--only-binary", ":all:", str(wheel)],
        capture_output=True, text=True, timeout=900, cwd=work, env=clean_env(),
    )  # fmt: skip
    assert install.returncode == 0, install.stderr[-3000:]
    where = subprocess.run(
        [str(py), "-c", "import sloshy, sloshy._core; print(sloshy._core.__file__)"],
        capture_output=True, text=True, timeout=60, cwd=work, env=clean_env(), check=True,
    )  # fmt: skip
    assert Path(where.stdout.strip()).resolve().is_relative_to(venv.resolve())

    out = work / "run"
    run = subprocess.run(
        [str(venv / "bin" / "sloshy"), "run", "dam-break", "--until", "0.05", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=work, env=clean_env(),
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for name in ("checkpoint.npz", "series.pvd", "frame_00000.vtu", "run.json"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "animation.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert (out / "last_frame.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
