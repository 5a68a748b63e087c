"""Rendering and plots: MP4 through imageio-ffmpeg's writer, GIF through Pillow, and no drawing
that touches the caller's matplotlib backend or pyplot's figures."""

from __future__ import annotations

import gc
import subprocess
import sys
import textwrap
import warnings

import pytest

from sloshy import io, scenes
from sloshy.render import _spacing, render


def _frames(out, n: int = 4):
    """`n` frames of a small dam break in folder `out` (npz)."""
    w = scenes.dam_break(res_x=12, res_y=8, fluid_width=4, fluid_height=4)
    with io.writer(out, "npz") as wr:
        for _ in range(n):
            wr.write(w)
            w.step(20)
    return w


def test_mp4_holds_one_video_frame_per_frame(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    _frames(tmp_path, 4)
    path, png = render(tmp_path, path=tmp_path / "a.mp4", fps=10)
    assert path == tmp_path / "a.mp4" and png.read_bytes()[:4] == b"\x89PNG"
    assert path.read_bytes()[4:8] == b"ftyp"  # an ISO media file (MP4)
    # imageio-ffmpeg's reader leaves its ffmpeg pipes to the garbage collector (a
    # ResourceWarning, which this suite turns into an error): collected here, inside the block
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        frames = list(reader)
        del reader
        gc.collect()
    # the 640 x 440 canvas (8 x 5.5 in at 80 dpi) padded to whole 16-pixel macroblocks
    assert meta["codec"] == "h264" and meta["fps"] == 10.0 and meta["size"] == (640, 448)
    assert len(frames) == 4 and all(len(f) == 640 * 448 * 3 for f in frames)
    assert not list(tmp_path.glob(".a.mp4*"))  # no temporary file left


def test_mp4_without_imageio_ffmpeg_names_the_argument_and_the_extra(tmp_path, monkeypatch):
    _frames(tmp_path, 2)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # `import imageio_ffmpeg` fails
    with pytest.raises(RuntimeError, match=r"^path: .*imageio-ffmpeg .*pip install 'sloshy\[io\]'"):
        render(tmp_path, path=tmp_path / "a.mp4")
    assert not list(tmp_path.glob("*.mp4")) and not (tmp_path / "last_frame.png").exists()
    render(tmp_path)  # a GIF needs no ffmpeg
    assert (tmp_path / "animation.gif").read_bytes()[:6] == b"GIF89a"


def test_spacing_is_the_frames_own_else_estimated_for_old_frames(tmp_path):
    w = _frames(tmp_path, 1)
    frame = io.read_frames(tmp_path)[0]
    assert frame["spacing"] == w.spacing == _spacing(frame)
    old = {k: v for k, v in frame.items() if k != "spacing"}  # written before spacing was stored
    assert _spacing(old) == pytest.approx(w.spacing)


def test_drawing_leaves_the_backend_and_pyplot_alone(tmp_path):
    """render, plot(ax=...), the tradeoff and validation plots draw on their own Agg canvas:
    in a process on the svg backend with one pyplot figure open, the backend stays svg and
    pyplot still holds just that figure. plot() without ax is the one that makes a pyplot
    figure, on the caller's backend (as a notebook wants)."""
    _frames(tmp_path / "run", 3)
    script = textwrap.dedent(
        f"""
        import matplotlib
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        from matplotlib.figure import Figure
        import numpy as np
        from sloshy import plotting, scenes, tradeoff
        from sloshy.render import render
        from sloshy.validation import plots
        from sloshy.validation.cases import CaseResult

        plt.figure()
        render({str(tmp_path / "run")!r})
        w = scenes.dam_break(res_x=12, res_y=8, fluid_width=4, fluid_height=4)
        plotting.plot(w, ax=Figure().subplots())
        row = dict(case="c", label="c", setting="s", level="fine", resolution=10,
                   status="ok", wall_s=1.0, error=0.1, message="")
        tradeoff.pareto([row], {str(tmp_path / "pareto.png")!r})
        t = np.linspace(0.0, 0.1, 5)
        result = CaseResult("taylor_green", "TG", 10, 0.1, 0.2, "m", 1, 0, 1, 1.0,
                            series={{"t": t, "ke": np.exp(-t)}})
        plots.plot(result, {str(tmp_path)!r})
        print(matplotlib.get_backend(), plt.get_fignums())
        w.plot()
        print(matplotlib.get_backend(), plt.get_fignums())
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert out == ["svg [1]", "svg [1, 2]"]
    for name in ("run/animation.gif", "run/last_frame.png", "pareto.png", "taylor_green.png"):
        assert (tmp_path / name).stat().st_size > 0
