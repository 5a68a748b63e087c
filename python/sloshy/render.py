"""Animations of a frame series (``sloshy render DIR``): a GIF (Pillow) or an MP4 (imageio-ffmpeg,
with its own ffmpeg), and a PNG of the last frame; fluid coloured by speed, pressure or density,
walls in grey. Drawn on a Figure with its own Agg canvas: the caller's matplotlib backend and
pyplot's figures are left alone."""

from __future__ import annotations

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


def _imageio_ffmpeg():
    """The imageio_ffmpeg module, once it has found an ffmpeg executable (its own binary, or
    one named by IMAGEIO_FFMPEG_EXE, conda's or the system's); RuntimeError naming `path` if
    it is not installed or has none."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RuntimeError(
            "path: an .mp4 needs imageio-ffmpeg (pip install 'sloshy[io]'); or give a .gif path"
        ) from None
    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as e:
        raise RuntimeError(f"path: an .mp4 needs an ffmpeg executable: {e}") from None
    return imageio_ffmpeg


def render(
    out: str | Path,
    color: str = "speed",
    path: str | Path | None = None,
    fps: int = 20,
    max_frames: int = 300,
) -> tuple[Path, Path]:
    """Renders the frames in folder `out` to `path` (default out/animation.gif; .mp4 needs
    imageio-ffmpeg, ``pip install 'sloshy[io]'``) and out/last_frame.png. Returns both paths.
    The matplotlib backend in use and pyplot's figures are left as they are."""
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
    ffmpeg = _imageio_ffmpeg() if path.suffix == ".mp4" else None  # fail before drawing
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
    size = canvas.get_width_height(physical=True)
    sink = _GifSink(tmp, fps) if ffmpeg is None else _Mp4Sink(tmp, fps, size, ffmpeg)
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
        sink.discard()  # an interrupted MP4 also stops its ffmpeg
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

    def discard(self) -> None:
        self.images.clear()


class _Mp4Sink:
    """Frames (RGB arrays) into an MP4 with imageio-ffmpeg's writer (H.264, yuv420p: plays
    everywhere), padded with white to whole 16-pixel macroblocks so that ffmpeg need not
    rescale them."""

    BLOCK = 16

    def __init__(self, path: Path, fps: int, size: tuple[int, int], imageio_ffmpeg):
        w, h = size
        dw, dh = -w % self.BLOCK, -h % self.BLOCK  # white columns right, rows below
        self.pad = ((0, dh), (0, dw), (0, 0))
        self.path = path
        self.writer = imageio_ffmpeg.write_frames(
            str(path),
            (w + dw, h + dh),
            fps=fps,  # codec: imageio-ffmpeg's first H.264 encoder (libx264 in its own ffmpeg)
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            macro_block_size=self.BLOCK,
            ffmpeg_log_level="error",
        )
        self.writer.send(None)  # start ffmpeg

    def add(self, rgb: np.ndarray) -> None:
        frame = np.pad(rgb, self.pad, constant_values=255)
        try:
            self.writer.send(np.ascontiguousarray(frame))
        except OSError as e:  # ffmpeg quit: the generator has stopped it
            raise RuntimeError(f"render: ffmpeg failed to write the MP4: {e}") from None

    def close(self) -> None:
        self.writer.close()  # waits for ffmpeg to finish the file
        if not self.path.is_file() or self.path.stat().st_size == 0:
            raise RuntimeError("render: ffmpeg failed to write the MP4")

    def discard(self) -> None:
        self.writer.close()  # ffmpeg stops (a no-op after close)
