"""sloshy: fast 2D SPH (smoothed particle hydrodynamics) fluid simulation with a Rust core.

Example::

    import sloshy
    w = sloshy.scenes.dam_break()      # a 48 x 32 tank with a 16 x 16 block of fluid
    w.step(2000)                       # 1 s of simulated time, GIL released
    w.positions, w.densities           # numpy arrays, in insertion order

The submodules (``sloshy.io``, ``sloshy.checkpoint``, ``sloshy.render``, ``sloshy.sweep``, ...)
are attributes of the package after ``import sloshy``; those that need optional packages
import them when first used.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from . import checkpoint, io, scenes
from ._core import (
    DivergenceError,
    PreflightError,
    PreflightWarning,
    SphWorld,
    __version__,
    sample_box_walls,
    sample_lattice,
    sample_polygon,
    sample_polyline,
)
from .scenes import SceneError

#: Submodules imported on first access (`sloshy.render`, ...): they pull in matplotlib or
#: the sweep and validation machinery, which `import sloshy` alone need not load.
_LAZY = ("cli", "dataset", "plotting", "render", "sweep", "tradeoff", "validation")

__all__ = [
    "DivergenceError",
    "PreflightError",
    "PreflightWarning",
    "SceneError",
    "SphWorld",
    "__version__",
    "checkpoint",
    "io",
    "sample_box_walls",
    "sample_lattice",
    "sample_polygon",
    "sample_polyline",
    "scenes",
]


def __getattr__(name: str) -> ModuleType:
    if name in _LAZY:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'sloshy' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
