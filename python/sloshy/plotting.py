"""Matplotlib drawing of a world or a frame: fluid coloured by a field, walls in grey."""

from __future__ import annotations

from typing import Any

import numpy as np

FIELDS = ("speed", "pressure", "density")


def _marker_size(ax, spacing: float, n: int) -> float:
    """Scatter marker area (points^2) for particles `spacing` apart in data units."""
    (x0, _), (x1, _) = ax.transData.transform([(0.0, 0.0), (1.0, 0.0)])
    pts_per_unit = abs(x1 - x0) * 72.0 / ax.figure.dpi
    return max(0.5, (0.9 * spacing * pts_per_unit) ** 2)


def draw(
    ax, positions, values, kind, field: str, spacing: float, vmin=None, vmax=None, bounds=None
):
    """Draws one frame's particles on `ax` (walls first, if any, then the fluid), within
    `bounds` = (lower, upper) corners or the particles' own; returns the fluid's artist."""
    fluid = kind == 0
    walls = ~fluid
    lo, hi = bounds if bounds is not None else (positions.min(axis=0), positions.max(axis=0))
    pad = 0.02 * max(hi - lo)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.apply_aspect()  # the axes box shrinks to the aspect now, so marker sizes fit it
    s = _marker_size(ax, spacing, len(positions))
    if walls.any():
        # squares a little wider than the spacing, so a wall reads as a solid
        wall_s = s * (1.15 / 0.9) ** 2
        ax.scatter(*positions[walls].T, s=wall_s, c="0.55", marker="s", linewidths=0)
    art = ax.scatter(
        *positions[fluid].T,
        s=s,
        c=values[fluid],
        cmap="viridis",
        vmin=vmin,
        vmax=vmax,
        linewidths=0,
    )
    return art


def field_values(frame: dict[str, Any], field: str) -> np.ndarray:
    if field == "speed":
        return np.linalg.norm(frame["velocities"], axis=1)
    if field in ("pressure", "density"):
        return np.asarray(frame[field])
    raise ValueError(f"color: must be one of {', '.join(FIELDS)}, got {field!r}")


def color_limits(values: np.ndarray, field: str) -> tuple[float, float]:
    """Robust colour limits of the fluid's `values` of `field`: the 1st to 99th percentile
    (speed: 0 to the 99th), so that a few splashing or squeezed particles do not set the scale
    and wash out the rest (render and plot use the same)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(values, [1, 99])
    if field == "speed":
        lo = 0.0
    if not hi > lo:  # a uniform field: any scale around it
        lo, hi = lo - 0.5, hi + 0.5
    return float(lo), float(hi)


def plot(
    world,
    ax=None,
    color: str = "speed",
    size: float | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
):
    """The drawing behind SphWorld.plot(): the colour scale spans vmin..vmax, each by default
    from :func:`color_limits` of the fluid's values.

    With no `ax` the figure is a new pyplot figure, on whatever backend the caller uses (inline
    in a notebook, a window after plt.show()); nothing here selects a backend. To draw off
    pyplot, pass an axes of your own Figure (``Figure().subplots()``)."""
    from .io import frame_arrays

    frame = frame_arrays(world)
    values = field_values(frame, color)
    lo, hi = color_limits(values[frame["kind"] == 0], color)
    vmin, vmax = (lo if vmin is None else vmin), (hi if vmax is None else vmax)
    if not vmax > vmin:
        raise ValueError(f"vmin, vmax: vmin must be below vmax, got {vmin} and {vmax}")
    if ax is None:
        import matplotlib.pyplot as plt  # the caller's interactive figure (the user's backend)

        _, ax = plt.subplots(figsize=(7, 5))
    art = draw(
        ax, frame["positions"], values, frame["kind"], color, size or world.spacing, vmin, vmax
    )
    ax.figure.colorbar(art, ax=ax, label=color)
    ax.set_title(f"t = {world.time:.4g}, {world.n_fluid} fluid particles")
    return ax
