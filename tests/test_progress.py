"""The one progress display of run, sweep and tradeoff (sloshy.progress)."""

from __future__ import annotations

import io as textio

import pytest

from sloshy import progress as progress_mod
from sloshy.progress import Progress


class _Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = _Clock()
    monkeypatch.setattr(progress_mod.time, "perf_counter", c)
    return c


def test_plain_lines_at_each_tenth_and_at_the_end(clock):
    out = textio.StringIO()
    p = Progress(10.0, file=out)
    for k in range(1, 11):
        clock.t += 1.0
        p.update(k, f"step {k}")
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10  # ten tenths crossed; the end was just shown, not repeated
    assert lines[-1].startswith("[" + "#" * 24 + "]") and "step 10" in lines[-1]
    assert "ETA 0 s" in lines[-1]


def test_an_interrupted_run_shows_where_it_stopped(clock):
    out = textio.StringIO()
    p = Progress(10.0, file=out)
    clock.t += 1.0
    p.update(3.2, "running")
    clock.t += 0.1
    p.update(3.5, "stopped")  # within the same tenth: not shown until close
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "running" in lines[0]
    assert "stopped" in lines[-1] and lines[-1].startswith("[########" + " " * 16 + "]")


def test_eta_after_a_resume_counts_only_this_runs_progress(clock):
    # resumed at 90 of 100: 5 more units in 1 s leave 5 units, about 1 s; the old estimate
    # (wall / fraction - wall) said 1 / 0.95 - 1 = 0.05 s
    p = Progress(100.0, done=90.0, file=textio.StringIO())
    clock.t += 1.0
    p.update(95.0)
    assert p.eta() == pytest.approx(1.0)
    fresh = Progress(100.0, file=textio.StringIO())
    clock.t += 1.0
    fresh.update(50.0)
    assert fresh.eta() == pytest.approx(1.0)


def test_no_progress_yet_has_no_estimate(clock):
    p = Progress(10.0, done=3.0, file=textio.StringIO())
    assert p.eta() != p.eta()  # NaN
    assert "ETA ?" in p.line()


class _Terminal(textio.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_the_rich_bar(clock):
    out = _Terminal()
    p = Progress(4.0, file=out)
    assert p._bar is not None
    for k in range(1, 5):
        clock.t += 0.5
        p.update(k, f"run {k}")
    p.close()
    assert "run 4" in out.getvalue()
