"""sloshy.tradeoff: the grid runs, is scored against the validation references, resumes from its
cache, and its table, advice and plot say what the rows say."""

import json
import math

import pytest

import sloshy
from sloshy import cli, tradeoff
from sloshy.validation import cases

SMALL = {"cases": ["poiseuille"], "settings": ["wcsph", "wcsph-summation-walls"]}


def test_a_small_grid_writes_table_plot_and_cache(tmp_path):
    rows = tradeoff.run(tmp_path, resolutions=["coarse"], progress=None, **SMALL)
    assert [(r["case"], r["setting"], r["resolution"]) for r in rows] == [
        ("poiseuille", "wcsph", 10),
        ("poiseuille", "wcsph-summation-walls", 10),
    ]
    assert all(r["status"] == "ok" and r["steps"] > 0 and r["particles"] == 100 for r in rows)
    # the same numbers as the validation case run directly (the baseline is the case itself)
    direct = cases.poiseuille(10)
    assert rows[0]["error"] == pytest.approx(direct.error, rel=1e-12)
    # the summation walls' no-slip is measurably worse in a channel (22 % against 1.4 %)
    assert rows[1]["error"] > 5 * rows[0]["error"]
    for name in ("results.jsonl", "table.csv", "table.md", "pareto.png", "machine.json"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "table.md").read_text()
    assert "wcsph-summation-walls" in md and "Pick for an error of" in md
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["setting"] == "wcsph"


def test_a_sweep_resumes_where_it_stopped(tmp_path, monkeypatch):
    tradeoff.run(tmp_path, resolutions=["coarse"], progress=None, **SMALL)
    # an interrupted write leaves half a line: it is ignored and that run is redone
    with (tmp_path / "results.jsonl").open("a") as f:
        f.write('{"key": "trunc')
    calls = []
    real = tradeoff.run_one

    def counting(*a):
        calls.append(a)
        return real(*a)

    monkeypatch.setattr(tradeoff, "run_one", counting)
    rows = tradeoff.run(
        tmp_path, cases=["poiseuille"], settings=["wcsph", "wcsph-f32"],
        resolutions=["coarse"], progress=None,
    )  # fmt: skip
    assert [c[2] for c in calls] == ["wcsph-f32"]  # only the new run
    assert [r["setting"] for r in rows] == ["wcsph", "wcsph-f32"]
    # single precision gives the same error to well under its round-off budget
    assert rows[1]["error"] == pytest.approx(rows[0]["error"], rel=1e-3)
    tradeoff.run(tmp_path, fresh=True, resolutions=["coarse"], progress=None, **SMALL)
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 2


def test_the_cache_is_keyed_by_the_build(tmp_path, monkeypatch):
    """A row of another build of the core (another SHA-256 of the compiled module) is not
    reused, and leaves the cache when a sweep starts."""
    rows = tradeoff.run(tmp_path, resolutions=["coarse"], progress=None, **SMALL)
    assert json.loads(rows[0]["key"])[-1] == tradeoff.build()
    assert tradeoff.build().startswith(sloshy.__version__ + "+")
    monkeypatch.setattr(tradeoff, "build", lambda: "0.0.0+another")
    calls = []
    real = tradeoff.run_one
    monkeypatch.setattr(tradeoff, "run_one", lambda *a: calls.append(a) or real(*a))
    tradeoff.run(tmp_path, resolutions=["coarse"], progress=None, **SMALL)
    assert len(calls) == 2  # both runs again, none read from the cache
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2
    assert all(json.loads(json.loads(line)["key"])[-1] == "0.0.0+another" for line in lines)


def test_pareto_front_and_advice():
    def row(setting, wall, err, status="ok"):
        return {"case": "c", "setting": setting, "level": "fine", "resolution": 20,
                "wall_s": wall, "error": err, "status": status}  # fmt: skip

    rows = [row("a", 1.0, 0.1), row("b", 2.0, 0.2), row("c", 3.0, 0.01), row("d", 0.5, math.nan),
            row("e", 0.1, 0.5, "failed")]  # fmt: skip
    # b is slower and worse than a: dominated; failed and NaN runs are not on the front
    assert [r["setting"] for r in tradeoff._front(rows)] == ["a", "c"]
    text = tradeoff.advice(rows)["c"]
    assert text.index("a at resolution 20") < text.index("c at resolution 20")
    table = tradeoff.summary(rows)
    assert "| b | 0.2 / 2.00 s |" in table and "| e | failed |" in table


def test_a_failed_run_is_a_row_not_an_exception(tmp_path, monkeypatch):
    monkeypatch.setitem(tradeoff.SETTINGS, "broken", ({"dt_safety": -1.0}, "invalid on purpose"))
    rows = tradeoff.run(
        tmp_path, cases=["poiseuille"], settings=["broken"], resolutions=["coarse"], progress=None
    )
    assert rows[0]["status"] == "failed" and "dt_safety" in rows[0]["message"]
    assert "failed: ValueError" in (tmp_path / "table.md").read_text()


def test_bad_names_are_rejected_before_running(tmp_path):
    with pytest.raises(ValueError, match="cases: unknown case 'nope'"):
        tradeoff.run(tmp_path, cases=["nope"], progress=None)
    with pytest.raises(ValueError, match="settings: unknown setting"):
        tradeoff.run(tmp_path, settings=["nope"], progress=None)
    with pytest.raises(ValueError, match="resolutions"):
        tradeoff.run(tmp_path, resolutions=["medium"], progress=None)


def test_the_command(tmp_path, capsys):
    assert cli.main(["tradeoff", "--list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in tradeoff.SETTINGS)
    out = tmp_path / "t"
    code = cli.main(["tradeoff", "--out", str(out), "--cases", "couette", "--settings",
                     "wcsph,delta-sph", "--resolutions", "coarse"])  # fmt: skip
    assert code == 0
    text = capsys.readouterr()
    assert "2 runs, 0 failed, 0 refused up front" in text.out
    assert "[2/2] couette coarse (10) delta-sph" in text.err
    assert cli.main(["tradeoff", "--out", str(out), "--cases", "nope"]) == 2
