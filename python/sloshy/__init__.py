"""sloshy: fast 2D SPH (smoothed particle hydrodynamics) fluid simulation with a Rust core.

Example::

    import sloshy
    w = sloshy.scenes.dam_break()      # the seed's scene: 48 x 32 tank, 16 x 16 fluid block
    w.step(2000)                       # 1 s of simulated time, GIL released
    w.positions, w.densities           # numpy arrays, in insertion order
"""

from . import scenes
from ._core import (
    DivergenceError,
    PreflightError,
    PreflightWarning,
    SphWorld,
    __version__,
    sample_box_walls,
    sample_lattice,
)

__all__ = [
    "DivergenceError",
    "PreflightError",
    "PreflightWarning",
    "SphWorld",
    "__version__",
    "sample_box_walls",
    "sample_lattice",
    "scenes",
]
