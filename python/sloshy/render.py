"""Animations of a frame series (``sloshy render DIR``): a GIF (Pillow) or an MP4 (ffmpeg), and
a PNG of the last frame; fluid coloured by speed, pressure or density, walls in grey. Drawn on
a Figure with its own Agg canvas: the caller's matplotlib backend and pyplot's figures are left
alone."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .io import read_frames
from .plotting import color_limits, draw, field_values


def _spacing(frame: dict) -> float:
    """The particle spacing: the frame's own field data, else (frames written before it was
    stored) the median nearest-neighbour distance of up to 200 particles to all others."""
    if "spacing" in frame:
        return float(frame["spacing"])
    positions = frame["positions"]
    sample = positions[:: max(1, len(positions) // 200)]
    best = np.full(len(sample), np.inf)
    for lo in range(0, len(positions), 20_000):
        chunk = positions[lo : lo + 20_000]
        d = np.linalg.norm(sample[:, None, :] - chunk[None, :, :], axis=-1)
        d[d == 0] = np.inf  # the particle itself (and exact duplicates)
        best = np.minimum(best, d.min(axis=1))
    finite = best[np.isfinite(best)]
    return float(np.median(finite)) if len(finite) else 1.0


def _ffmpeg() -> str | None:
    """An ffmpeg executable: the one on the PATH, else imageio-ffmpeg's, else None."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            return None
    return exe


def render(
    out: str | Path,
    color: str = "speed",
    path: str | Path | None = None,
    fps: int = 20,
    max_frames: int = 300,
) -> tuple[Path, Path]:
    """Renders the frames in folder `out` to `path` (default out/animation.gif; .mp4 needs
    ffmpeg) and out/last_frame.png. Returns both paths. The matplotlib backend in use and
    pyplot's figures are left as they are."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    series = read_frames(out)  # lazy: each frame below is read once, then kept for the passes
    if len(series) > max_frames:  # keep the file small: every k-th frame, always the last
        keep = np.unique(
            np.append(np.linspace(0, len(series) - 1, max_frames).astype(int), len(series) - 1)
        )
        frames = [series[int(i)] for i in keep]
    else:
        frames = list(series)
    path = Path(path) if path is not None else out / "animation.gif"
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"path: must end in .gif or .mp4, got {path.name!r}")
    ffmpeg = _ffmpeg() if path.suffix == ".mp4" else None
    if path.suffix == ".mp4" and ffmpeg is None:
        raise RuntimeError(
            "render: MP4 needs ffmpeg on the PATH (or pip install imageio-ffmpeg); "
            "use a .gif path instead"
        )
    values = [field_values(f, color)[f["kind"] == 0] for f in frames]
    allv = np.concatenate(values) if values else np.zeros(1)
    # robust colour limits: a few splashing particles must not wash out the rest
    vmin, vmax = color_limits(allv, color)
    spacing = _spacing(frames[0])
    fig = Figure(figsize=(8, 5.5))
    canvas = FigureCanvasAgg(fig)  # this figure's own renderer: no backend, no pyplot
    ax = fig.subplots()
    # fixed axes over the whole run; the first draw makes the artists, later frames only move
    # them (about 10x faster than redrawing each frame)
    lo = np.min([f["positions"].min(axis=0) for f in frames], axis=0)
    hi = np.max([f["positions"].max(axis=0) for f in frames], axis=0)
    last = frames[-1]
    art = draw(
        ax,
        last["positions"],
        field_values(last, color),
        last["kind"],
        color,
        spacing,
        vmin,
        vmax,
        bounds=(lo, hi),
    )
    walls = ax.collections[0] if len(ax.collections) > 1 else None
    title = ax.set_title(f"t = {last['time']:.3f}   ({color})")

    def show(k: int):
        f = frames[k]
        fluid = f["kind"] == 0
        art.set_offsets(f["positions"][fluid])
        art.set_array(field_values(f, color)[fluid])
        if walls is not None:
            walls.set_offsets(f["positions"][~fluid])
        title.set_text(f"t = {f['time']:.3f}   ({color})")
        return []

    fig.colorbar(art, ax=ax, label=color)
    png = out / "last_frame.png"
    fig.savefig(png, dpi=100)
    # the animation: the static parts (axes, walls that do not move, colour bar) drawn once,
    # then per frame only the particles and the title (blitting; about 5x faster than
    # redrawing the figure)
    fig.set_dpi(80)
    moving = walls is not None and any(
        not np.array_equal(f["positions"][f["kind"] != 0], last["positions"][last["kind"] != 0])
        for f in frames
    )
    animated = [a for a in (walls if moving else None, art, title) if a is not None]
    for a in animated:
        a.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    sink = _GifSink(tmp, fps) if path.suffix == ".gif" else _Mp4Sink(tmp, fps, canvas, ffmpeg)
    try:
        for k in range(len(frames)):
            canvas.restore_region(background)
            show(k)
            for a in animated:
                ax.draw_artist(a)
            canvas.blit(fig.bbox)
            sink.add(np.asarray(canvas.buffer_rgba())[:, :, :3])
        sink.close()
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path, png


class _GifSink:
    """Frames (RGB arrays) into an animated GIF, with Pillow."""

    def __init__(self, path: Path, fps: int):
        self.path, self.fps, self.images = path, fps, []

    def add(self, rgb: np.ndarray) -> None:
        from PIL import Image

        # an adaptive palette per frame, as GIF needs (256 colours)
        self.images.append(Image.fromarray(np.ascontiguousarray(rgb)).quantize(256))

    def close(self) -> None:
        first, *rest = self.images
        first.save(
            self.path,
            format="GIF",
            save_all=True,
            append_images=rest,
            duration=round(1000 / self.fps),
            loop=0,
        )


class _Mp4Sink:
    """Frames (RGB arrays) piped to ffmpeg (H.264, yuv420p: plays everywhere)."""

    def __init__(self, path: Path, fps: int, canvas, ffmpeg: str):
        import subprocess

        w, h = canvas.get_width_height(physical=True)
        self.proc = subprocess.Popen(
            [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
             "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-vf",
             "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
             "-f", "mp4", str(path)],
            stdin=subprocess.PIPE,
        )  # fmt: skip

    def add(self, rgb: np.ndarray) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(np.ascontiguousarray(rgb).tobytes())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        if self.proc.wait() != 0:
            raise RuntimeError("render: ffmpeg failed to write the MP4")
