"""The sloshy command (run, render, info, sweep) and TOML scene files."""

from __future__ import annotations

import csv
import re
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sloshy
from conftest import examples
from sloshy import io, scenes
from sloshy.cli import main

SCENE = """
[world]
h = 0.5
domain = [0, 0, 20, 12]
viscosity = 0.08

[run]
until = 0.5
every = 250

[[box]]
lower = [0, 0]
size = [20, 12]

[[fluid]]
lower = [1, 1]
size = [6, 6]

[[polygon]]
points = [[12, 1], [15, 1], [13.5, 4]]

[[wall]]
points = [[8, 8], [11, 8]]
layers = 1
"""


def test_scene_file_builds_the_world(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    w, run = scenes.load(p)
    assert run == {"until": 0.5, "every": 250}
    assert w.n_fluid == 12 * 12 and w.domain == (0.0, 0.0, 20.0, 12.0)
    b = w.boundary_positions
    inside_triangle = (b[:, 0] > 12) & (b[:, 0] < 15) & (b[:, 1] > 1) & (b[:, 1] < 4)
    assert inside_triangle.sum() > 10
    assert ((np.abs(b[:, 1] - 8.25) < 1e-9) & (b[:, 0] > 8) & (b[:, 0] < 11)).sum() == 6
    # the same scene from Python, with the same names
    import tomllib

    w2, _ = scenes.build(tomllib.loads(SCENE))
    np.testing.assert_array_equal(w2.boundary_positions, b)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("size = [6, 6]", "size = [6, 6]\ncolour = 3"),
            r"s\.toml:18: fluid\[0\]\.colour: unknown key",
        ),
        (
            ("size = [6, 6]", "size = [6.3, 6]"),
            r"s\.toml:17: fluid\[0\]\.size: .*multiple of the spacing",
        ),
        (
            ("lower = [1, 1]", "lower = [1, 'a']"),
            r"s\.toml:16: fluid\[0\]\.lower: must be two numbers",
        ),
        (
            ("viscosity = 0.08", "viscosity = -1"),
            r"s\.toml:5: world\.viscosity: must be non-negative",
        ),
        (("[[wall]]", "[[walls]]"), r"s\.toml:22: unknown section \[walls\]"),
        (
            ("points = [[8, 8], [11, 8]]\n", ""),
            r"s\.toml:22: wall\[0\]: missing points",
        ),
        (
            ("until = 0.5", "until = 0.5\nsteps_per_frame = 2"),
            r"s\.toml:9: run\.steps_per_frame: unknown",
        ),
        (("h = 0.5", "h = 0.5 0.3"), r"s\.toml: .*line 3"),
        (("until = 0.5", 'until = "x"'), r"s\.toml:8: run\.until: must be a positive number"),
        (("until = 0.5", "until = -1"), r"s\.toml:8: run\.until: must be a positive number"),
        (("every = 250", "every = 0"), r"s\.toml:9: run\.every: must be a whole number >= 1"),
        (
            ("every = 250", 'every = 250\nformat = "vtu"'),
            r"s\.toml:10: run\.format: must be one of vtk, npz, hdf5, got 'vtu'",
        ),
        (
            ("every = 250", "every = 250\nsteps = 10"),
            r"s\.toml:10: run\.steps: give until or steps",
        ),
        (("every = 250", "frame_time = 0.1"), r"s\.toml:9: run\.frame_time: is for time_step"),
    ],
)
def test_scene_errors_name_the_key_and_line(tmp_path, change, message):
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace(*change, 1))
    with pytest.raises(scenes.SceneError, match=message):
        scenes.load(p)


# Scene files that write the same kind of mistake in each form TOML allows; the line of the
# key at fault holds `# <-` (the test finds it in the text, not through the locator).
_FORMS = [
    (  # dotted keys at the top level
        """
world.h = 0.5
world.domain = [0, 0, 20, 12]
world.viscosity = -1  # <-
""",
        r"world\.viscosity: must be non-negative",
    ),
    (  # quoted parts of a dotted key
        """
"world".h = 0.5
'world'."viscosity" = -1  # <-
""",
        r"world\.viscosity: must be non-negative",
    ),
    (  # an inline table
        """
world = {h = 0.5, dt = "x"}  # <-
""",
        r"world\.dt: must be a real number",
    ),
    (  # a key of an inline table that is unknown
        """
world = {h = 0.5, domain = [0, 0,
         20, 12], viscosty = 1}  # <-
""",
        r"world\.viscosty: unknown key",
    ),
    (  # [[fluid]] entries as an array of inline tables, the second one wrong
        """
fluid = [
    {lower = [1, 1], size = [6, 6]},
    {lower = [8, 1], size = [6.3, 6]},  # <-
]

[world]
h = 0.5
""",
        r"fluid\[1\]\.size: .*multiple of the spacing",
    ),
    (  # an unknown key in such an entry
        """
fluid = [{lower = [1, 1], size = [6, 6]},
         {lower = [8, 1], size = [6, 6], colour = 3}]  # <-
""",
        r"fluid\[1\]\.colour: unknown key",
    ),
    (  # [fluid] as a single table, not an array of tables
        """
[world]
h = 0.5

[fluid]
lower = [1, 1]
size = [6.3, 6]  # <-
""",
        r"fluid\[0\]\.size: .*multiple of the spacing",
    ),
    (  # the second [[box]], its key dotted and quoted
        """
[[box]]
lower = [0, 0]
size = [20, 12]

[[box]]
"lower" = [0, 0]
size = [20, 12]
layers = 0  # <-
""",
        r"box\[1\]\.layers: must be an integer >= 1",
    ),
    (  # [run] as an inline table after quotes in a comment and a multi-line string
        """
world.h = 0.5  # a "quoted" comment ]
probe = [{name = '''across = [1,
# not a comment ]''', points = [[1, 1]]}]
run = {until = 1, every = 0}  # <-
""",
        r"run\.every: must be a whole number >= 1",
    ),
    (  # a probe's line as an inline table
        """
[[probe]]
points = [[1, 1]]

[[probe]]
name = "across"
line = {start = [1, 1], end = [5, 1], n = 1}  # <-
""",
        r"probe\[1\]\.line\.n: must be an integer >= 2",
    ),
]


@pytest.mark.parametrize(
    ("text", "message"),
    _FORMS,
    ids=["dotted", "quoted", "inline", "inline-multiline", "inline-array", "inline-array-key",
         "single-table", "second-array-table", "inline-after-strings", "probe-line"],
)  # fmt: skip
def test_scene_errors_name_the_line_in_every_form_of_toml(tmp_path, text, message):
    lines = text.splitlines()
    line = next(n for n, ln in enumerate(lines, 1) if ln.endswith("# <-"))
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(scenes.SceneError, match=rf"^{re.escape(str(p))}:{line}: {message}"):
        scenes.load(p)


def _toml_paths(value, path=()):
    """Every key path of a parsed TOML value: keys of tables, indices of arrays."""
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for k, v in items:
        yield (*path, k)
        if isinstance(v, dict | list):
            yield from _toml_paths(v, (*path, k))


# TOML that a line-by-line reading gets wrong: strings holding quotes, brackets, `#` and `=`
# over several lines, a date with a space, a sub-table of an array entry, CRLF line ends.
_TRICKY = "\r\n".join(
    [
        r'a.b = """x = [1',
        r'# \""" ]"""" # c',
        "t = 1979-05-27 07:32:00Z",
        "[[f]]",
        "[[f]]",
        "[f.sub]",
        "k = '''",
        "'''",
        "m = [",
        "  {x = 1},  # ]",
        "  {'y.z' = [2,",
        "3]},",
        "]",
        "",
    ]
)
_TRICKY_LINES = {
    ("a", "b"): 1,
    ("t",): 3,
    ("f",): 4,
    ("f", 1): 5,
    ("f", 1, "sub"): 6,
    ("f", 1, "sub", "k"): 7,
    ("f", 1, "sub", "m", 1): 11,
    ("f", 1, "sub", "m", 1, "y.z", 1): 12,
}


@pytest.mark.parametrize("name", [*scenes.scene_files(), "forms", "tricky"])
def test_the_toml_locator_finds_every_key_tomllib_reads(name):
    """Oracle: the paths the locator's scanner finds are exactly tomllib's, in the bundled
    scene files, in every form above and in tricky TOML (whose lines are checked too)."""
    import tomllib

    from sloshy.scenes import _key_lines

    texts = {"forms": [t for t, _ in _FORMS], "tricky": [_TRICKY]}.get(name)
    for text in texts or [scenes.scene_files()[name].read_text()]:
        assert set(_key_lines(text)) == set(_toml_paths(tomllib.loads(text)))
    if name == "tricky":
        lines = _key_lines(_TRICKY)
        assert {p: lines[p] for p in _TRICKY_LINES} == _TRICKY_LINES


@settings(max_examples=examples(200))
@given(
    st.lists(st.sampled_from([*"[]{}=,.\"'#\\ \na1", "a = ", "[[a]]", '"""', "'''"]), max_size=20)
)
def test_the_toml_locator_ends_on_any_text(pieces):
    text = "".join(pieces)
    """Text that is not TOML (scenes.build takes any source) ends the scan, with lines that
    are in the text, never an exception or an endless loop."""
    from sloshy.scenes import _key_lines

    assert all(1 <= n <= text.count("\n") + 1 for n in _key_lines(text).values())


def test_run_writes_frames_checkpoint_and_animation(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "dam-break", "--until", "0.2", "--every", "100", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "frames          5 written, 5 in" in text and "animation" in text
    frames = io.read_frames(out)
    # the clock sums dt = 5e-4 with compensation: frame times are the exact multiples
    assert [f["time"] for f in frames] == [0.0, 0.05, 0.1, 0.15, 0.2]
    assert [f["step"] for f in frames] == [0, 100, 200, 300, 400]
    gif = (out / "animation.gif").read_bytes()
    assert gif[:6] in (b"GIF87a", b"GIF89a")
    assert (out / "last_frame.png").read_bytes()[:4] == b"\x89PNG"
    # resume from the checkpoint to a later time: the same series goes on, with the run's own
    # format and frame interval, and the state continues bitwise as one run would
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--until", "0.3",
                 "--no-render"]) == 0  # fmt: skip
    frames = io.read_frames(out)
    assert [f["step"] for f in frames] == [0, 100, 200, 300, 400, 500, 600]
    # the animation of the first part would show other frames than the folder holds: gone
    assert not (out / "animation.gif").exists() and not (out / "last_frame.png").exists()
    resumed = sloshy.SphWorld.load(out / "checkpoint.npz")
    straight = scenes.dam_break()
    straight.step(600)
    np.testing.assert_array_equal(resumed.positions, straight.positions)
    np.testing.assert_array_equal(frames[-1]["positions"][: straight.n_fluid], straight.positions)
    assert resumed.time == straight.time == 0.3


@pytest.mark.parametrize("fmt", ["npz", "hdf5", "vtk"])
def test_interrupted_run_resumes_into_one_series(tmp_path, fmt):
    """A run stopped between frames (as Ctrl-C does) and resumed without --until finishes the
    original run: frames keep their cadence, none is repeated, stale later frames are dropped."""
    out = tmp_path / "r"
    args = ["run", "hydrostatic", "--steps", "250", "--every", "100", "--format", fmt]
    assert main([*args, "--out", str(out), "--no-render"]) == 0
    assert [f["step"] for f in io.read_frames(out)] == [0, 100, 200, 250]
    # pretend the run was interrupted at step 130, with frames up to step 250 on disk
    w = scenes.BUILTIN["hydrostatic"][0]()
    w.step(130)
    w.save(out / "checkpoint.npz")
    info = out / "run.json"
    info.write_text(info.read_text().replace('"until": 0.125', '"until": 0.2'))
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--no-render"]) == 0
    frames = io.read_frames(out)
    assert [f["step"] for f in frames] == [0, 100, 200, 300, 400]
    straight = scenes.BUILTIN["hydrostatic"][0]()
    straight.step(400)
    np.testing.assert_array_equal(frames[-1]["positions"][: straight.n_fluid], straight.positions)
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--format",
                 "npz" if fmt != "npz" else "vtk"]) == 2  # fmt: skip


ADAPTIVE_SCENE = """
[world]
solver = "dfsph"
time_step = "adaptive"
dt = 0.01
domain = [0, 0, 24, 16]

[[box]]
lower = [0, 0]
size = [24, 16]

[[fluid]]
lower = [1.25, 1.25]
size = [6, 6]
"""


def test_adaptive_run_spaces_frames_in_time_and_resumes(tmp_path, capsys):
    """With an adaptive dt steps vary, so `sloshy run` puts frames at multiples of a frame
    time; a resumed run keeps that cadence and ends bitwise where an unbroken one does."""
    scene = tmp_path / "a.toml"
    scene.write_text(ADAPTIVE_SCENE)
    out = tmp_path / "a"
    args = ["run", str(scene), "--format", "npz", "--no-render", "--frame-time", "0.1"]
    assert main([*args, "--until", "0.5", "--out", str(out)]) == 0
    times = [f["time"] for f in io.read_frames(out)]
    np.testing.assert_allclose(times, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], atol=1e-12)
    assert main(["run", "--resume", str(out / "checkpoint.npz"), "--until", "0.8",
                 "--no-render"]) == 0  # fmt: skip
    frames = io.read_frames(out)
    np.testing.assert_allclose([f["time"] for f in frames], np.arange(9) / 10, atol=1e-12)
    straight = scenes.load(scene)[0]
    for k in range(1, 9):  # the run's frame landings, k times the frame time
        straight.step_until(k * 0.1)
    np.testing.assert_array_equal(frames[-1]["positions"][: straight.n_fluid], straight.positions)
    # counting steps makes no sense with steps of varying length
    assert main([*args, "--steps", "10", "--out", str(tmp_path / "b")]) == 2
    assert "--frame-time" in capsys.readouterr().err


def test_run_a_scene_file_in_npz_and_render_by_pressure(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    out = tmp_path / "o"
    assert main(["run", str(p), "--format", "npz", "--out", str(out), "--no-render"]) == 0
    # dt = 0.0005 (the seed default): 1000 steps to t = 0.5, a frame every 250 steps
    # including t = 0 -> frames at steps 0, 250, 500, 750, 1000
    assert len(list(out.glob("frame_*.npz"))) == 5
    assert main(["render", str(out), "--color", "pressure"]) == 0
    from PIL import Image

    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 5
    # MP4 through imageio-ffmpeg's writer: one video frame per frame
    assert main(["render", str(out), "--color", "density", "--output", str(out / "a.mp4")]) == 0
    import imageio_ffmpeg

    assert (out / "a.mp4").read_bytes()[4:8] == b"ftyp"
    assert imageio_ffmpeg.count_frames_and_secs(str(out / "a.mp4"))[0] == 5
    assert main(["render", str(out), "--output", str(out / "a.avi")]) == 2


def test_ctrl_c_leaves_complete_output(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sloshy.cli", "run", "dam-break", "--until", "1000",
         "--every", "200", "--out", str(out), "--no-render"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a suite started as a background job passes SIGINT on ignored: the child gets the
        # default disposition, so that Python installs its KeyboardInterrupt handler
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    # frame 4's file: frame 3 is then listed in series.pvd too (a signal between a frame's
    # file and its entry leaves one frame fewer listed, complete all the same)
    deadline = time.time() + 60
    while not (out / "frame_00004.vtu").exists() and time.time() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in stdout
    names = [d.get("file") for d in ET.parse(out / "series.pvd").getroot().iter("DataSet")]
    assert len(names) >= 4 and all((out / n).exists() for n in names)
    assert len(io.read_frames(out)) == len(names)  # every listed frame reads
    assert sloshy.SphWorld.load(out / "checkpoint.npz").steps > 0


def test_info_lists_versions(capsys):
    assert main(["info"]) == 0
    text = capsys.readouterr().out
    assert f"sloshy       {sloshy.__version__}" in text and "f64 and f32" in text


def test_sweep_on_a_local_dask_cluster(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        textwrap.dedent("""
        [sweep]
        scene = "dam-break"
        steps = 40
        out = "table.csv"

        [grid]
        "world.viscosity" = [0.0, 0.08]

        [[runs]]
        "world.dt" = 0.05          # far too large: this run blows up, the others go on
    """)
    )
    from sloshy.sweep import run_sweep

    rows, table = run_sweep(sweep, workers=2, processes=False, progress=False)
    assert table == tmp_path / "table.csv"
    with table.open() as f:
        got = list(csv.DictReader(f))
    assert [r["run"] for r in got] == ["0", "1", "2"]
    assert [r["status"] for r in got] == ["ok", "ok", "error"]
    assert "DivergenceError" in got[2]["error"]
    # the pre-flight check saw it coming and said so in the row, not on stderr
    assert got[2]["warnings"] == "dt_above_limit" and got[0]["warnings"] == ""
    assert got[0]["world.viscosity"] == "0.0" and got[1]["world.viscosity"] == "0.08"
    assert int(got[0]["steps"]) == 40 and int(got[0]["n_fluid"]) == 1024
    assert float(got[0]["kinetic_energy"]) != float(got[1]["kinetic_energy"])


def test_sweep_generates_a_data_set_on_worker_processes(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        textwrap.dedent("""
        [sweep]
        scene = "s.toml"
        steps = 60
        out = "table.parquet"
        frames = "data"
        every = 20

        [grid]
        "fluid[0].size" = [[4, 4], [6, 4]]

        [[runs]]
        "world.viscosity" = 0.0
    """)
    )
    assert main(["sweep", str(sweep), "--workers", "2"]) == 0
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "table.parquet").to_pylist()
    assert [r["status"] for r in table] == ["ok", "ok", "ok"]
    # h = 0.5: two particles per unit length; the third run keeps the scene's 6 x 6 block
    assert [r["n_fluid"] for r in table] == [8 * 8, 12 * 8, 12 * 12]
    assert [r["world.viscosity"] for r in table] == [None, None, 0.0]  # every run's parameters
    for r in table:
        frames = io.read_frames(r["frames"])
        assert [f["time"] for f in frames] == pytest.approx([0, 0.01, 0.02, 0.03])  # dt 5e-4
        assert (frames[-1]["kind"] == 0).sum() == r["n_fluid"]


def test_builtin_scene_files_list_print_and_run(tmp_path, capsys):
    assert main(["scenes"]) == 0
    listing = capsys.readouterr().out
    for name in ["dam-break", "hydrostatic", "obstacle"]:
        assert name in listing
    assert "a 12 x 16 column of water collapses along a 40 x 24 tank (scene file" in listing
    assert main(["scenes", "obstacle"]) == 0
    text = capsys.readouterr().out
    mine = tmp_path / "mine.toml"
    mine.write_text(text)  # the printed file is a scene of one's own, the same world
    a, run = scenes.load(mine)
    b, _ = scenes.load(scenes.scene_files()["obstacle"])
    np.testing.assert_array_equal(a.boundary_positions, b.boundary_positions)
    assert run["until"] > 0 and a.n_fluid == 24 * 32
    out = tmp_path / "o"
    assert main(["run", "obstacle", "--steps", "40", "--every", "20", "--out", str(out),
                 "--no-render"]) == 0  # fmt: skip
    assert len(io.read_frames(out)) == 3
    assert main(["scenes", "no-such-scene"]) == 2
    assert main(["run", "no-such-scene"]) == 2
    assert "neither a built-in scene" in capsys.readouterr().err


def test_run_section_steps_and_frame_time_are_used(tmp_path):
    """[run] steps sets the run's length, [run] frame_time an adaptive run's frame spacing."""
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace("until = 0.5\nevery = 250", "steps = 60\nevery = 20"))
    assert main(["run", str(p), "--format", "npz", "--out", str(tmp_path / "f"),
                 "--no-render"]) == 0  # fmt: skip
    assert [f["step"] for f in io.read_frames(tmp_path / "f")] == [0, 20, 40, 60]
    a = tmp_path / "a.toml"
    a.write_text(ADAPTIVE_SCENE + "\n[run]\nuntil = 0.3\nframe_time = 0.1\n")
    assert main(["run", str(a), "--format", "npz", "--out", str(tmp_path / "a"),
                 "--no-render"]) == 0  # fmt: skip
    times = [f["time"] for f in io.read_frames(tmp_path / "a")]
    np.testing.assert_allclose(times, [0.0, 0.1, 0.2, 0.3], atol=1e-12)
    # the command line still wins: --until over the file's steps
    assert main(["run", str(p), "--until", "0.02", "--format", "npz", "--out",
                 str(tmp_path / "g"), "--no-render"]) == 0  # fmt: skip
    assert io.read_frames(tmp_path / "g")[-1]["step"] == 40


def test_bad_scene_file_values_are_reported_not_raised(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace("until = 0.5", 'until = "x"'))
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sloshy run: {p}:8: run.until: must be a positive number")
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "args",
    [["--threads", "0"], ["--every", "0"], ["--frame-time", "0"], ["--steps", "0"],
     ["--until", "-1"], ["--every", "x"], ["--until", "nan"]],
)  # fmt: skip
def test_zero_and_negative_options_are_refused(tmp_path, capsys, args):
    with pytest.raises(SystemExit) as e:
        main(["run", "hydrostatic", "--out", str(tmp_path / "o"), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {args[0]}: must be a" in err and "> 0, got" in err
    assert not (tmp_path / "o").exists()


def test_version_and_python_m_sloshy_are_the_command_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out == f"sloshy {sloshy.__version__}\n"
    assert main(["scenes"]) == 0
    listing = capsys.readouterr().out
    for argv, expected in (
        (["--version"], f"sloshy {sloshy.__version__}\n"),
        (["scenes"], listing),
    ):
        out = subprocess.run([sys.executable, "-m", "sloshy", *argv], capture_output=True,
                             text=True, check=True, timeout=60)  # fmt: skip
        assert out.stdout == expected
    text = subprocess.run([sys.executable, "-m", "sloshy", "--help"], capture_output=True,
                          text=True, check=True, timeout=60).stdout  # fmt: skip
    assert "summary" in text and "seed" not in text


def test_resume_refuses_a_scene_and_an_earlier_end(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "hydrostatic", "--steps", "100", "--every", "50", "--out", str(out),
                 "--no-render"]) == 0  # fmt: skip
    ck = str(out / "checkpoint.npz")
    before = [f["step"] for f in io.read_frames(out)]
    capsys.readouterr()
    # a scene named with --resume would be silently ignored: refused
    assert main(["run", "obstacle", "--resume", ck]) == 2
    assert "--resume continues the scene saved in its checkpoint" in capsys.readouterr().err
    # an end before (or at) the checkpoint's time t = 0.05: nothing to run, refused
    assert main(["run", "--resume", ck, "--until", "0.02"]) == 2
    assert "--until 0.02 is not after the checkpoint's time 0.05" in capsys.readouterr().err
    assert main(["run", "--resume", ck]) == 2  # the run it continues is complete
    assert "complete (t = 0.05)" in capsys.readouterr().err
    assert [f["step"] for f in io.read_frames(out)] == before  # the output is untouched
    damaged = tmp_path / "bad.npz"
    damaged.write_bytes(b"not a checkpoint")
    assert main(["run", "--resume", str(damaged)]) == 2
    assert f"{damaged}: damaged checkpoint" in capsys.readouterr().err


def _sweep_file(tmp_path, text: str):
    (tmp_path / "s.toml").write_text(SCENE)
    p = tmp_path / "sweep.toml"
    p.write_text(textwrap.dedent(text))
    return p


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[sweep]\nscene = "s.toml"\nstep = 40\n',
         r"sweep\.toml:3: sweep\.step: unknown key; known: scene, until, steps, out"),
        ('[sweep]\nscene = "s.toml"\nevery = 0\n', r"sweep\.toml:3: sweep\.every: must be"),
        ('[sweep]\nscene = "s.toml"\n[grid]\n"world.viscosty" = [0.0, 0.1]\n',
         r"sweep\.toml:4: grid\.world\.viscosty: unknown key 'viscosty' of \[world\]; known: "),
        ('[sweep]\nscene = "s.toml"\n[[runs]]\n"fluid[3].size" = [2, 2]\n',
         r"sweep\.toml:4: runs\[0\]\.fluid\[3\]\.size: there is no fluid\[3\]"),
        ('[sweep]\nscene = "s.toml"\n[[runs]]\n"fluid.size" = [2, 2]\n',
         r"runs\[0\]\.fluid\.size: \[\[fluid\]\] entries are numbered"),
        ('[sweep]\nscene = "s.toml"\n[grid]\n"run.until" = [1, 2]\n',
         r"grid\.run\.until: unknown section 'run'"),
        ('[sweep]\nscene = "dam-break"\n[grid]\n"world.res" = [48]\n',
         r"grid\.world\.res: unknown argument of dam-break; known: .*res_x"),
        ('[sweep]\nscene = "s.toml"\n[[runs]]\n"world.h" = 0.5\n[[runs]]\n"world.h" = -1\n',
         r"sweep\.toml:6: runs\[1\]\.world\.h: must be positive"),
        ('[sweep]\nscene = "s.toml"\n[grid]\n"world.solver" = ["wcsph", "dsph"]\n',
         r"sweep\.toml:4: grid\.world\.solver: .*dsph"),
        ('[sweep]\nscene = "s.toml"\n[scan]\n', r"sweep\.toml:3: unknown section\(s\) scan"),
    ],
)  # fmt: skip
def test_sweep_keys_are_checked_before_any_run(tmp_path, text, message):
    """A typo in a sweep file is one error up front, naming the file, line and known keys,
    not a failed row per run (configs() runs before the cluster starts)."""
    from sloshy.sweep import configs

    with pytest.raises(scenes.SceneError, match=message):
        configs(_sweep_file(tmp_path, text))


def test_sweep_runs_use_the_scene_run_section(tmp_path):
    from sloshy.sweep import configs

    cfgs, _ = configs(_sweep_file(tmp_path, '[sweep]\nscene = "s.toml"\n'))
    assert [(c["until"], c["steps"], c["every"]) for c in cfgs] == [(0.5, None, 250)]
    cfgs, _ = configs(_sweep_file(tmp_path, '[sweep]\nscene = "s.toml"\nsteps = 7\n'))
    assert [(c["steps"], c["every"]) for c in cfgs] == [(7, 250)]
