"""Sweeps record each run as it finishes and resume where they stopped (sloshy.sweep)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from sloshy import scenes
from sloshy.cli import main
from sloshy.sweep import configs, run_sweep

# six short runs of the seed's dam break (about 0.1 s each)
SWEEP = """
[sweep]
scene = "dam-break"
steps = 300
out = "table.csv"

[grid]
"world.viscosity" = [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]
"""


def _sweep(tmp_path, text: str = SWEEP) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(textwrap.dedent(text))
    return p


def _complete_rows(table: Path) -> list[dict[str, str]]:
    """The rows of the lines that a killed sweep finished writing (ending in a line break);
    each must be whole: every column, a key, a status."""
    data = table.read_bytes()
    lines = data[: data.rfind(b"\n") + 1].decode().splitlines()
    rows = list(csv.DictReader(lines))
    for r in rows:
        assert None not in r and None not in r.values(), r
        assert len(r["key"]) == 16 and r["status"] == "ok" and float(r["wall_s"]) > 0
    return rows


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_a_sweep_killed_half_way_resumes_without_rerunning(tmp_path, capsys, sig):
    sweep = _sweep(tmp_path)
    table = tmp_path / "table.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sloshy", "sweep", str(sweep), "--workers", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        # a suite started as a background job passes SIGINT on ignored; restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        deadline = time.time() + 60
        while time.time() < deadline and proc.poll() is None:
            if table.exists() and len(_complete_rows(table)) >= 1:
                break
            time.sleep(0.005)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:  # the workers of a killed sweep are orphans in its process group
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    before = _complete_rows(table)
    assert 1 <= len(before) < 6  # killed half way
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert f"runs are recorded in {table}; `sloshy sweep" in err and "--resume" in err
    else:
        assert proc.returncode == -signal.SIGKILL
    capsys.readouterr()
    assert main(["sweep", str(sweep), "--workers", "1", "--resume"]) == 0
    assert "6/6 runs" in capsys.readouterr().err
    with table.open() as f:
        after = list(csv.DictReader(f))
    cfgs, _ = configs(sweep)
    assert [r["run"] for r in after] == [str(i) for i in range(6)]  # every run, once
    assert [r["key"] for r in after] == [c["key"] for c in cfgs]
    assert all(r["status"] == "ok" for r in after)
    by_key = {r["key"]: r for r in after}
    for r in before:  # the runs done before the kill were not run again: the same row
        assert by_key[r["key"]] == r
    resumed = [r for r in after if r not in before]
    assert len(resumed) == 6 - len(before)
    assert min(r["finished"] for r in resumed) > max(r["finished"] for r in before)


def test_a_lost_worker_loses_only_the_runs_it_held(tmp_path):
    """A worker killed mid-run fails its runs as "lost" (Dask retrying nothing here), the
    other runs finish, and --resume runs only the lost ones."""
    import dask
    from dask.distributed import Client, LocalCluster

    sweep = _sweep(tmp_path)
    table = tmp_path / "table.csv"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        )
    try:
        with Client(cluster) as client:
            victim = next(iter(client.run(os.getpid).values()))
        got: dict = {}
        kwargs = {"scheduler": cluster.scheduler_address, "progress": False}
        t = threading.Thread(target=lambda: got.update(r=run_sweep(sweep, **kwargs)))
        t.start()
        deadline = time.time() + 60
        while time.time() < deadline and not (table.exists() and _complete_rows(table)):
            time.sleep(0.005)
        os.kill(victim, signal.SIGKILL)
        t.join(60)
        rows, _ = got["r"]
        status = [r["status"] for r in rows]
        assert 1 <= status.count("lost") <= 2 and status.count("ok") == 6 - status.count("lost")
        assert all("KilledWorker" in r["error"] for r in rows if r["status"] == "lost")
        done = {r["key"]: r for r in rows if r["status"] == "ok"}
        rows, _ = run_sweep(sweep, resume=True, **kwargs)
    finally:
        cluster.close()
    assert [r["status"] for r in rows] == ["ok"] * 6
    assert all(done[r["key"]] == r for r in rows if r["key"] in done)


def test_parquet_tables_resume_from_their_journal(tmp_path):
    """A Parquet table's rows go to TABLE.partial.jsonl as they finish; a half-written last
    line is dropped; an extended sweep file runs only its new runs."""
    text = SWEEP.replace('"table.csv"', '"t.parquet"').replace(", 0.06, 0.08, 0.1]", "]")
    sweep = _sweep(tmp_path, text)
    rows, table = run_sweep(sweep, workers=2, processes=False, progress=False)
    journal = tmp_path / "t.parquet.partial.jsonl"
    assert table.exists() and not journal.exists() and len(rows) == 3
    # a sweep of two more runs, killed after one and in the middle of writing another
    sweep = _sweep(tmp_path, text.replace("0.04]", "0.04, 0.06, 0.08]"))
    cfgs, _ = configs(sweep)
    assert [c["key"] for c in cfgs[:3]] == [r["key"] for r in rows]  # keys: parameters
    extra = dict(rows[0], run=3, key=cfgs[3]["key"], **{"world.viscosity": 0.06})
    journal.write_text(json.dumps(extra) + "\n" + json.dumps(extra)[:40])
    got, _ = run_sweep(sweep, workers=2, processes=False, progress=False, resume=True)
    assert [r["run"] for r in got] == [0, 1, 2, 3, 4] and not journal.exists()
    assert got[:3] == rows and got[3] == extra  # not run again
    assert got[4]["world.viscosity"] == 0.08 and got[4]["status"] == "ok"
    import pyarrow.parquet as pq

    assert pq.read_table(table).to_pylist() == got


def test_resume_refuses_a_table_of_other_runs(tmp_path):
    sweep = _sweep(tmp_path, SWEEP.replace(", 0.04, 0.06, 0.08, 0.1]", "]"))
    run_sweep(sweep, workers=1, processes=False, progress=False)
    sweep = _sweep(tmp_path, SWEEP.replace("steps = 300", "steps = 200"))
    with pytest.raises(scenes.SceneError, match=r"table\.csv: 2 row\(s\) of runs that .*sweep"):
        run_sweep(sweep, resume=True, progress=False)
