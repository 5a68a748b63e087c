#!/usr/bin/env python3
"""sloshy beside the peer libraries, on 2D dam breaks, in one run on one machine.

    python3 benches/peers.py --peers-dir HARNESS      # install missing peers, run all, print tables
    SLOSHY_PEERS_DIR=HARNESS python3 benches/peers.py --peers "pysplishsplash taichi" --repeats 3
    python3 benches/peers.py --only-sloshy --sizes "5000 20000 80000"

The peers run through a benchmark harness that is not part of this repository: a folder,
given by --peers-dir or the SLOSHY_PEERS_DIR environment variable, holding run_all.sh (runs
each peer's own 2D dam break in the peer's own virtualenv; reads PEERS_OUT, VENVS and RESULTS
from the environment) and summarize.py (prints the tables of a results file). sloshy runs
through this script, in a subprocess pinned the same way (the first N CPUs, thread count N):
each run prints one JSON line in the format of the peer scripts, all lines go to one results
file, and the harness's summarize.py prints the tables. Nothing is copied from elsewhere:
every number comes from this run. --only-sloshy runs without the harness too (it then prints
sloshy's per-run lines and the results file, not the harness's tables).

sloshy's scene is its default dam break (the seed's: a 48 x 32 tank, a 16 x 16 column, two wall
layers, h = dx) at the resolution that puts about N particles in the column, with the seed's
parameters and the seed's acoustic CFL number (dt = 5e-4 at dx = 0.5, scaled with dx). Its
stepping time excludes building the scene and the first step, like the peers'.

With --docs FILE (docs/performance.md), the tables of the run are also written into FILE
between its `<!-- peers-table:begin -->` and `<!-- peers-table:end -->` lines, with the date,
the command and the results file (copied to docs/bench/); --from RESULTS rewrites them from an
earlier run's results file without running anything.

Needs sloshy installed in the running Python (pip install .); installs the peers on first use
(PySPH compiles for about 8 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def pin(threads: int) -> None:
    """The peers' pinning: thread variables and the first `threads` CPUs."""
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        os.environ[k] = str(threads)
    try:
        os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:threads])
    except (AttributeError, OSError):
        pass


def run_sloshy(n_fluid: int, precision: str, threads: int, steps: int) -> dict:
    """One sloshy dam break; returns the peers' JSON record."""
    pin(threads)
    import numpy as np

    import sloshy

    load0 = round(os.getloadavg()[0], 2)
    t0 = time.perf_counter()
    side = max(2, round(math.sqrt(n_fluid)))  # particles along the 16-unit column
    dx = 16.0 / side
    w = sloshy.scenes.dam_break(h=dx, dt=5e-4 * dx / 0.5, precision=precision, threads=threads)
    w.step(1)  # the first step (first touch of the arrays) counts as setup, as for the peers
    setup = time.perf_counter() - t0
    c0, s0 = time.process_time(), time.perf_counter()
    w.step(steps)
    wall = time.perf_counter() - s0
    cpu = time.process_time() - c0
    nf = w.n_fluid
    nb_fluid = len(w.neighbor_pairs()) / nf
    nb_wall = len(w.boundary_neighbor_pairs()) / nf
    return {
        "peer": "sloshy",
        "solver": f"WCSPH (seed: summation density, Tait, Morris visc., sympl. Euler), {precision}",
        "n_fluid": nf,
        "n_boundary": w.n_boundary,
        "steps": steps,
        "sim_time": w.time,
        "dt": w.dt,
        "wall_s": wall,
        "setup_s": setup,
        "particle_steps_per_s": nf * steps / wall,
        "threads": threads,
        "version": f"sloshy {sloshy.__version__}",
        "dtype": "float32" if precision == "f32" else "float64",
        "spacing": w.spacing,
        "smoothing_length": w.h,
        "support_radius": w.support_radius,
        "kernel": "cubic spline (M4)",
        "neighbors_avg": nb_fluid + nb_wall,
        "cpu_s": cpu,
        "load_before": load0,
        "finite": bool(np.isfinite(w.positions).all()),
        "front_x_final": float(w.positions[:, 0].max()),
    }


def sloshy_steps(n: int) -> int:
    """Steps per run: about 5 to 10 s of stepping at 10 M particle-steps/s."""
    return int(min(4000, max(200, 6e7 / n)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peers", default="pysplishsplash pysph jax_sph taichi")
    ap.add_argument("--sizes", default="5000 20000 80000")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--precisions", default="f32 f64")
    ap.add_argument("--only-sloshy", action="store_true")
    scratch = Path(tempfile.gettempdir()) / "sloshy-peers"
    ap.add_argument("--out", default=os.environ.get("PEERS_OUT", str(scratch / "out")))
    ap.add_argument("--venvs", default=os.environ.get("VENVS", str(scratch / "venvs")))
    ap.add_argument(
        "--peers-dir",
        default=os.environ.get("SLOSHY_PEERS_DIR"),
        help="the peers benchmark harness folder (run_all.sh, summarize.py); "
        "default $SLOSHY_PEERS_DIR",
    )
    ap.add_argument("--docs", help="also write the tables into this markdown file")
    ap.add_argument("--from", dest="from_results", help="tables from this results file, no runs")
    ap.add_argument(
        "--sloshy-run",
        nargs=4,
        metavar=("N", "PRECISION", "THREADS", "STEPS"),
        help=argparse.SUPPRESS,
    )
    args = ap.parse_args()

    if args.sloshy_run:
        n, precision, threads, steps = args.sloshy_run
        print(json.dumps(run_sloshy(int(n), precision, int(threads), int(steps))))
        return 0

    peers = Path(args.peers_dir) if args.peers_dir else None
    if peers is not None and not (peers / "run_all.sh").is_file():
        ap.error(f"--peers-dir {peers}: no run_all.sh there")
    command = shlex.join(["python3", "benches/peers.py", *sys.argv[1:]])
    if args.from_results:
        if peers is None or not args.docs:
            ap.error("--from needs --docs and the harness (--peers-dir) for its tables")
        results = Path(args.from_results)
        write_docs(Path(args.docs), results, summary(peers, results), command)
        return 0
    if peers is None and not args.only_sloshy:
        ap.error("the peers need their harness: give --peers-dir or SLOSHY_PEERS_DIR")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = out / f"results_{time.strftime('%Y%m%dT%H%M%S')}.jsonl"
    env = dict(os.environ, PEERS_OUT=str(out), VENVS=args.venvs, RESULTS=str(results))
    sizes = args.sizes.split()

    def sloshy_round(repeat: int) -> None:
        for n in sizes:
            for precision in args.precisions.split():
                cmd = [
                    sys.executable,
                    __file__,
                    "--sloshy-run",
                    n,
                    precision,
                    str(args.threads),
                    str(sloshy_steps(int(n))),
                ]
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                try:
                    rec = json.loads(p.stdout.strip().splitlines()[-1])
                except (IndexError, json.JSONDecodeError):
                    rec = {
                        "peer": "sloshy",
                        "error": f"exit code {p.returncode}",
                        "stdout_tail": (p.stdout + p.stderr)[-300:],
                    }
                rec.update(
                    {
                        "ts": time.strftime("%Y-%m-%dT%H:%M:%S"),
                        "repeat": repeat,
                        "args": f"--n-fluid {n} --precision {precision}",
                        "rc": p.returncode,
                    }
                )
                with results.open("a") as f:
                    f.write(json.dumps(rec) + "\n")
                pps = rec.get("particle_steps_per_s")
                print(
                    f"   sloshy {precision} N={rec.get('n_fluid')}: "
                    + (f"{pps / 1e6:.2f} M particle-steps/s" if pps else rec.get("error", "?")),
                    file=sys.stderr,
                )

    # sloshy before and after the peers, so that a change in machine load shows on both sides
    first = (args.repeats + 1) // 2
    for r in range(1, first + 1):
        sloshy_round(r)
    if peers is not None and not args.only_sloshy:
        peer_cmd = [
            "bash",
            str(peers / "run_all.sh"),
            "--peers",
            args.peers,
            "--sizes",
            args.sizes,
            "--repeats",
            str(args.repeats),
        ]
        print("running:", shlex.join(peer_cmd), file=sys.stderr)
        subprocess.run(peer_cmd, env=env, check=False)
    for r in range(first + 1, args.repeats + 1):
        sloshy_round(r)

    if peers is not None:
        summarize = [sys.executable, str(peers / "summarize.py"), str(results)]
        print(summary(peers, results))
        print()
        subprocess.run(summarize, check=False)
        if args.docs:
            write_docs(Path(args.docs), results, summary(peers, results), command)
    print(f"\nresults: {results}")
    return 0


BEGIN, END = "<!-- peers-table:begin -->", "<!-- peers-table:end -->"


def summary(peers: Path, results: Path) -> str:
    """The harness's pivot table of a results file, then sloshy's ratios over each peer."""
    cmd = [sys.executable, str(peers / "summarize.py"), str(results), "--pivot"]
    pivot = subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip()
    return pivot + "\n" + ratios_table(results)


def write_docs(doc: Path, results: Path, tables: str, command: str) -> None:
    """Replaces the lines between BEGIN and END in `doc` with `tables`, headed by the run's
    date, command and results file, which is copied next to the docs (docs/bench/)."""
    text = doc.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SystemExit(f"{doc}: needs one {BEGIN} line and one {END} line after it")
    bench = doc.parent / "bench"
    bench.mkdir(exist_ok=True)
    kept = bench / results.name
    if results.resolve() != kept.resolve():
        kept.write_text(results.read_text())
    rows = [json.loads(line) for line in results.read_text().splitlines() if line.strip()]
    day = min((r["ts"] for r in rows if r.get("ts")), default="")[:10] or "an unknown date"
    block = (
        f"{BEGIN}\n"
        f"Generated by `{command}` from the run of {day} (raw lines in "
        f"[bench/{kept.name}](bench/{kept.name})):\n\n"
        f"{tables.strip()}\n"
        f"{END}"
    )
    head, rest = text.split(BEGIN, 1)
    doc.write_text(head + block + rest.split(END, 1)[1])


def ratios_table(results: Path) -> str:
    """sloshy's median particle-steps/s over each peer row's, per size, as markdown."""
    rows = [json.loads(line) for line in results.read_text().splitlines() if line.strip()]
    rows = [r for r in rows if "error" not in r]

    def size(n: int) -> int:
        return min((5000, 20000, 80000), key=lambda t: abs(math.log(t / n)))

    med: dict[tuple[str, str, int], float] = {}
    groups: dict[tuple[str, str, int], list[float]] = {}
    for r in rows:
        groups.setdefault((r["peer"], r["solver"], size(r["n_fluid"])), []).append(
            r["particle_steps_per_s"]
        )
    for k, v in groups.items():
        med[k] = statistics.median(v)
    ours = {k: v for k, v in med.items() if k[0] == "sloshy"}
    theirs = {k: v for k, v in med.items() if k[0] != "sloshy"}
    if not ours or not theirs:
        return ""
    lines = [
        "",
        "sloshy median particle-steps/s over each peer's (same run, same machine):",
        "",
        "| sloshy row | peer row | ~5k | ~20k | ~80k |",
        "|---|---|---|---|---|",
    ]
    for _, ssolver, _s in sorted({(k[0], k[1], 0) for k in ours}):
        for peer, psolver, _p in sorted({(k[0], k[1], 0) for k in theirs}):
            cells = []
            for sz in (5000, 20000, 80000):
                a, b = ours.get(("sloshy", ssolver, sz)), theirs.get((peer, psolver, sz))
                cells.append(f"{a / b:.1f}x" if a and b else "")
            lines.append(f"| {ssolver[-3:]} | {peer}: {psolver[:40]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
