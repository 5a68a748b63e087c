"""Shared helpers and hypothesis profiles.

Profiles, chosen here explicitly (never left to hypothesis' own handling of CI):
SLOSHY_HYPOTHESIS=ci (what .ci/run sets; also the default where CI is set) is derandomized
(the same examples every run), without deadline and with at most CI_MAX_EXAMPLES examples for
tests that set no budget of their own; heavy tests also bound their own example counts so that
.ci/run stays well within its budget on 2 cores. SLOSHY_HYPOTHESIS=thorough runs ten times more
examples.
"""

from __future__ import annotations

import os

import numpy as np
from hypothesis import HealthCheck, settings

import sloshy

CI_MAX_EXAMPLES = 50
settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=CI_MAX_EXAMPLES,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough",
    max_examples=1000,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
PROFILE = os.environ.get("SLOSHY_HYPOTHESIS") or ("ci" if os.environ.get("CI") else None)
if PROFILE is not None:
    settings.load_profile(PROFILE)  # an unknown name raises InvalidArgument

# Example budgets of the property tests (multiplied by 10 in the thorough profile).
SCALE = 10 if PROFILE == "thorough" else 1


def examples(n: int) -> int:
    return n * SCALE


def jittered_block(
    rng: np.random.Generator, nx: int, ny: int, dx: float, jitter: float, origin=(0.0, 0.0)
) -> np.ndarray:
    """An nx x ny lattice of spacing dx, each point moved by up to jitter * dx."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    p = np.stack([i.ravel(), j.ravel()], axis=1).astype(float) * dx + 0.5 * dx
    p += np.asarray(origin, dtype=float)
    return p + rng.uniform(-jitter, jitter, size=p.shape) * dx


def snapshot(w: sloshy.SphWorld) -> dict[str, object]:
    """Everything observable about a world's state."""
    return {
        "positions": w.positions.copy(),
        "velocities": w.velocities.copy(),
        "densities": w.densities.copy(),
        "pressures": w.pressures.copy(),
        "boundary_positions": w.boundary_positions.copy(),
        "boundary_densities": w.boundary_densities.copy(),
        "boundary_pressures": w.boundary_pressures.copy(),
        "n_fluid": w.n_fluid,
        "n_boundary": w.n_boundary,
        "steps": w.steps,
        "time": w.time,
        "dt": w.dt,
    }


def assert_same_state(a: dict[str, object], b: dict[str, object]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


def steps_until_split(w: sloshy.SphWorld, at_least: int, at_most: int) -> list[int]:
    """Steps `w` at least `at_least` times and on until some step's force pass was computed
    by more than one worker thread, at most `at_most` times; returns the workers of each
    step. How many workers take pieces of a step is up to rayon's work stealing (measured on
    2 cores: 1 to 3 per step, but 1 in each of 80 steps while other processes kept both cores
    busy), and a thread test proves nothing unless the work split: the caller asserts that
    it did, then compares with as many steps on one thread."""
    workers: list[int] = []
    while len(workers) < at_least or (max(workers) < 2 and len(workers) < at_most):
        w.step()
        workers.append(w.force_pass_threads)
    return workers
