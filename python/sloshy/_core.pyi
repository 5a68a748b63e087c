"""Type stubs for the compiled extension ``sloshy._core`` (hand-written, checked by
``mypy.stubtest``)."""

import os
from collections.abc import Sequence
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "DivergenceError",
    "PreflightError",
    "PreflightWarning",
    "SphWorld",
    "__version__",
    "sample_box_walls",
    "sample_lattice",
    "sample_polygon",
    "sample_polyline",
]

__version__: str

class DivergenceError(RuntimeError):
    """A step produced a non-finite state or moved a fluid particle out of the domain."""

    step: int
    time: float
    particle: int
    reason: str

class PreflightWarning(UserWarning):
    """A pre-flight check found a problem before the first step after a change."""

class PreflightError(ValueError):
    """The pre-flight checks found a problem (with preflight="error"); nothing was stepped."""

    findings: list[tuple[str, str]]

@final
class SphWorld:
    def __new__(
        cls,
        *,
        h: float = 0.5,
        spacing: float | None = None,
        rest_density: float = 1000.0,
        gravity: npt.ArrayLike = (0.0, -9.8),
        viscosity: float = 0.08,
        gamma: float = 7.0,
        sound_speed: float | Literal["seed", "scene"] | None = None,
        dt: float = 5e-4,
        precision: Literal["f64", "f32", "float64", "float32"] = "f64",
        domain: npt.ArrayLike | None = None,
        eta: float = 0.01,
        clamp_pressure: bool = True,
        viscosity_form: Literal["symmetric", "seed"] = "symmetric",
        threads: int | None = None,
        neighbor_lists: bool = False,
        neighbor_skin: float = 0.25,
        periodic: tuple[bool, bool] = (False, False),
        body_force: npt.ArrayLike = (0.0, 0.0),
        ramp_time: float = 0.0,
        wall_model: Literal["summation", "adami"] = "summation",
        wall_slip: Literal["no-slip", "free-slip"] = "no-slip",
        background_pressure: float = 0.0,
        particle_shifting: float = 0.0,
        kernel: Literal["cubic_spline", "wendland_c2", "quintic_spline"] = "cubic_spline",
        solver: Literal["wcsph", "delta_sph", "dfsph"] = "wcsph",
        time_step: Literal["fixed", "adaptive"] = "fixed",
        dt_safety: float = 1.0,
        density_diffusion: float = 0.1,
        density_tolerance: float = 0.001,
        max_iterations: int = 100,
        preflight: Literal["warn", "error", "off"] = "warn",
        particle_mass: Literal["lattice", "seed"] = "lattice",
    ) -> SphWorld: ...
    def add_fluid(
        self, positions: npt.ArrayLike, velocities: npt.ArrayLike | None = None
    ) -> npt.NDArray[np.int64]: ...
    def add_boundary(
        self,
        positions: npt.ArrayLike,
        velocity: npt.ArrayLike = (0.0, 0.0),
        moving: bool | npt.ArrayLike = False,
    ) -> npt.NDArray[np.int64]: ...
    @property
    def boundary_moving(self) -> npt.NDArray[np.bool_]: ...
    @property
    def clock(self) -> tuple[int, float, float]: ...
    def set_clock(self, steps: int, time: float, carry: float = 0.0) -> None: ...
    def solver_state(self) -> dict[str, npt.NDArray[np.float64]]: ...
    def set_solver_state(self, state: dict[str, npt.ArrayLike]) -> None: ...
    def skip_preflight(self) -> None: ...
    def parameters(self) -> dict[str, Any]: ...
    def save(self, path: str | os.PathLike[str]) -> Any: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> SphWorld: ...
    def __reduce__(self) -> Any: ...
    def plot(
        self,
        ax: Any = None,
        color: str = "speed",
        size: float | None = None,
        vmin: float | None = None,
        vmax: float | None = None,
    ) -> Any: ...
    def set_boundary_velocity(
        self, velocity: npt.ArrayLike, indices: npt.ArrayLike | None = None
    ) -> None: ...
    def sample(
        self,
        points: npt.ArrayLike,
        fields: str | Sequence[str] = ("pressure", "velocity", "density"),
    ) -> dict[str, npt.NDArray[np.float64]]:
        """The fluid's fields at ``points`` ((P, 2) array-like, anywhere) for the current
        positions, as Shepard-normalised kernel interpolants over the fluid particles with the
        world's kernel W:

            f(x) = sum_j V_j f_j W(x - x_j) / sum_j V_j W(x - x_j),   V_j = m_j / rho_j.

        Returns a dict from each name in ``fields`` ("pressure", "velocity", "density"; one
        name or a sequence) to a float64 array: (P,) for pressure and density, (P, 2) for
        velocity. Walls do not enter. A constant field is reproduced exactly wherever the
        interpolant is defined; a point with no fluid particle strictly within the support
        radius (``support_radius``) gets NaN in every field. Periodic axes use the nearest
        image. Values are bitwise the same for any thread count. Non-finite points, a wrong
        shape or an unknown field name raise ValueError or TypeError naming the argument
        ("points: ...", "fields: ..."), and nothing changes."""
    def step(self, n: int = 1) -> None: ...
    def step_until(self, time: float) -> int: ...
    def check(self) -> list[tuple[str, str]]: ...
    def describe(self) -> str: ...
    def step_limits(self) -> dict[str, Any]: ...
    def solver_stats(self) -> dict[str, Any]: ...
    @property
    def force_pass_threads(self) -> int: ...
    @property
    def last_dt(self) -> float: ...
    @property
    def kernel(self) -> Literal["cubic_spline", "wendland_c2", "quintic_spline"]: ...
    @property
    def solver(self) -> Literal["wcsph", "delta_sph", "dfsph"]: ...
    @property
    def time_step(self) -> Literal["fixed", "adaptive"]: ...
    @property
    def particle_mass(self) -> Literal["lattice", "seed"]: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def velocities(self) -> npt.NDArray[np.float64]: ...
    @property
    def densities(self) -> npt.NDArray[np.float64]: ...
    @property
    def pressures(self) -> npt.NDArray[np.float64]: ...
    @property
    def boundary_positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def boundary_densities(self) -> npt.NDArray[np.float64]: ...
    @property
    def boundary_pressures(self) -> npt.NDArray[np.float64]: ...
    @property
    def n_fluid(self) -> int: ...
    @property
    def n_boundary(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @dt.setter
    def dt(self, value: float) -> None: ...
    @property
    def h(self) -> float: ...
    @property
    def spacing(self) -> float: ...
    @property
    def rest_density(self) -> float: ...
    @property
    def gravity(self) -> tuple[float, float]: ...
    @property
    def viscosity(self) -> float: ...
    @property
    def gamma(self) -> float: ...
    @property
    def sound_speed(self) -> float: ...
    @property
    def sound_speed_source(self) -> Literal["given", "seed", "scene"]: ...
    @property
    def stiffness(self) -> float: ...
    @property
    def mass(self) -> float: ...
    @property
    def support_radius(self) -> float: ...
    @property
    def precision(self) -> Literal["f64", "f32"]: ...
    @property
    def domain(self) -> tuple[float, float, float, float] | None: ...
    @property
    def clamp_pressure(self) -> bool: ...
    @property
    def viscosity_form(self) -> Literal["symmetric", "seed"]: ...
    @property
    def threads(self) -> int | None: ...
    @property
    def neighbor_lists(self) -> bool: ...
    @property
    def neighbor_skin(self) -> float: ...
    @property
    def neighbor_builds(self) -> int: ...
    @property
    def periodic(self) -> tuple[bool, bool]: ...
    @property
    def body_force(self) -> tuple[float, float]: ...
    @property
    def ramp_time(self) -> float: ...
    @property
    def wall_model(self) -> Literal["summation", "adami"]: ...
    @property
    def wall_slip(self) -> Literal["no-slip", "free-slip"]: ...
    @property
    def background_pressure(self) -> float: ...
    @property
    def particle_shifting(self) -> float: ...
    @property
    def boundary_velocities(self) -> npt.NDArray[np.float64]: ...
    def total_mass(self) -> float: ...
    def kinetic_energy(self) -> float: ...
    def linear_momentum(self) -> npt.NDArray[np.float64]: ...
    def max_density_error(self) -> float: ...
    def neighbor_pairs(self) -> npt.NDArray[np.int64]: ...
    def boundary_neighbor_pairs(self) -> npt.NDArray[np.int64]: ...

def sample_lattice(
    lower: npt.ArrayLike, size: npt.ArrayLike, spacing: float
) -> npt.NDArray[np.float64]: ...
def sample_box_walls(
    lower: npt.ArrayLike, size: npt.ArrayLike, spacing: float, layers: int
) -> npt.NDArray[np.float64]: ...
def sample_polyline(points: npt.ArrayLike, spacing: float, layers: int) -> npt.NDArray[np.float64]:
    """Wall particles along the polyline ``points`` ((N, 2), N >= 2): ``layers`` rows at
    (l + 1/2) spacings to the left of the direction of travel, each segment of length L split
    into max(1, round(L / spacing)) equal parts with a particle at the middle of each, and
    points within spacing / 2 of an earlier one (at the joints) dropped. An (M, 2) array."""

def sample_polygon(
    points: npt.ArrayLike, spacing: float, layers: int | None = None
) -> npt.NDArray[np.float64]:
    """The points of the lattice of spacing ``spacing`` (cell centres, anchored at the origin)
    inside the polygon ``points`` ((N, 2), N >= 3, even-odd rule), row by row; with
    ``layers``, only those within ``layers`` spacings of its edges (a hollow solid). An (M, 2)
    array."""
