"""validation.settings(...) and the cases' bookkeeping hold no module-level state: overrides
live in a context variable that each block sets and puts back, and each case's largest
density error is kept with its run."""

from __future__ import annotations

import contextvars
import threading

import pytest

from sloshy.validation import cases


def _kernel_and_dt() -> tuple[str, float]:
    w = cases._world(h=cases._h(0.1), spacing=0.1, dt=1e-3)
    p = w.parameters()
    return p["kernel"], p["dt"]


def test_settings_nest_replace_and_restore():
    assert _kernel_and_dt() == ("cubic_spline", 1e-3)
    with cases.settings(kernel="wendland_c2"):
        assert _kernel_and_dt()[0] == "wendland_c2"
        assert cases._h(0.1) == 1.3 * 0.1 * (1.5 / 1.3)
        with cases.settings(time_step="adaptive"):  # the inner block replaces the outer
            assert _kernel_and_dt() == ("cubic_spline", cases.ADAPTIVE_CAP * 1e-3)
        assert _kernel_and_dt() == ("wendland_c2", 1e-3)
        with pytest.raises(RuntimeError), cases.settings(precision="f32"):
            raise RuntimeError("a failed case")
        assert cases._world(h=0.13, spacing=0.1, dt=1e-3).precision == "f64"
    assert _kernel_and_dt() == ("cubic_spline", 1e-3)


def test_settings_belong_to_their_context():
    seen = {}
    with cases.settings(kernel="quintic_spline"):
        # a copied context carries the overrides; a new thread starts without them
        seen["copied"] = contextvars.copy_context().run(_kernel_and_dt)[0]
        t = threading.Thread(target=lambda: seen.update(thread=_kernel_and_dt()[0]))
        t.start()
        t.join()
    assert seen == {"copied": "quintic_spline", "thread": "cubic_spline"}


def test_the_largest_density_error_is_the_runs_own():
    r1 = cases.poiseuille(10)
    r2 = cases.poiseuille(10)  # the same case again: nothing carried over from the first run
    assert r1.max_density_error == r2.max_density_error > 0

    # two runs side by side keep their own peaks (a squeezed block: density above rest)
    def squeezed() -> cases._Run:
        w = cases._world(h=0.13, spacing=0.1, dt=1e-3, rest_density=1.0, sound_speed=10.0)
        w.add_fluid(cases.sample_lattice((0.0, 0.0), (0.8, 0.8), 0.08))
        return cases._Run(w)

    a, b = squeezed(), squeezed()
    a.until(0.01)
    assert a.peak_density_error > 0 and b.peak_density_error == 0
    assert a.max_density_error() >= a.peak_density_error
