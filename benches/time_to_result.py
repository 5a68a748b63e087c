#!/usr/bin/env python3
"""Time to a result: SPlisHSPlasH's own 2D dam break, run by SPlisHSPlasH and by sloshy in one
run on one machine, each front compared with Martin & Moyce's (1952) experiment.

    python3 benches/time_to_result.py --peers-dir HARNESS [--repeats 2] [--sizes "10000 2500 625"]
    python3 benches/time_to_result.py --only-sloshy

The scene is the one SPlisHSPlasH ships (DamBreakModel_2D: a 4 m x 4 m tank, a 1.5 m x 1.5 m
column in its lower left corner, g = 9.81 m/s^2), run for 0.5 s of simulated time. SPlisHSPlasH
runs through the peers harness (its WCSPH row: Becker & Teschner 2007, stiffness 50000,
Akinci et al. 2012 boundary particles; the harness's pysplishsplash_dambreak.py, in the
harness's virtualenv). sloshy is given only that geometry (the tank rounded to whole spacings,
three wall layers), the spacing (1.5 m / sqrt(n)), the solver and an adaptive time step: h, the
sound speed and everything else are its defaults.

Each row: steps, stepping wall time (building the scene and sampling the front not counted)
and the front error, mean |Z - Z_exp| over the experiment's points up to the end time, Z the
front's distance from the left wall over the column width a = 1.5 m, against T = t sqrt(g / a),
without a time shift (the experiment's gate opening is in it for every code alike). Prints a
markdown table, medians over the repeats, and then the time to a result of a given accuracy: for
each SPlisHSPlasH run the fastest sloshy run (any size, any setting) at least as close to the
experiment.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from peers import pin  # the peers' pinning (this script's folder is on the path)

A = 1.5  # column width and height (m)
TANK = 4.0  # tank width and height (m)
G = 9.81
T_END = 0.5  # simulated seconds


def experiment() -> np.ndarray:
    """Martin & Moyce's square-column front, (T, Z) rows."""
    from sloshy.validation.cases import martin_moyce

    return martin_moyce()["square"]["front"]


def front_error(t: np.ndarray, z: np.ndarray) -> float:
    """Mean |Z - Z_exp| over the experiment's points up to the run's end, no time shift."""
    exp = experiment()
    T, Z = t * math.sqrt(G / A), z / A
    inside = exp[:, 0] <= T[-1]
    return float(np.mean(np.abs(np.interp(exp[inside, 0], T, Z) - exp[inside, 1])))


def run_sloshy(n_fluid: int, solver: str, wall_model: str, threads: int) -> dict:
    """sloshy on the scene: given the geometry, the spacing, the solver and an adaptive step."""
    import sloshy

    pin(threads)
    dx = A / round(math.sqrt(n_fluid))
    layers = 3
    m = layers * dx
    tank = round(TANK / dx) * dx  # whole spacings: 4.005 m at dx = 0.015
    w = sloshy.SphWorld(
        spacing=dx,
        gravity=(0.0, -G),
        solver=solver,
        wall_model=wall_model,
        time_step="adaptive",
        domain=(-m, -m, tank + m, tank + m),
        threads=threads,
    )
    w.add_boundary(sloshy.sample_box_walls((-m, -m), (tank + 2 * m, tank + 2 * m), dx, layers))
    w.add_fluid(sloshy.sample_lattice((0.0, 0.0), (A, A), dx))
    t, z, wall = [0.0], [A], 0.0
    while w.time < T_END - 1e-12:
        start = time.perf_counter()
        w.step_until(min(T_END, w.time + 0.01))
        wall += time.perf_counter() - start
        t.append(w.time)
        z.append(float(w.positions[:, 0].max()) + 0.5 * dx)
    return {
        "code": f"sloshy {solver}, {wall_model} walls, f64, h = {w.h / dx:.2g} dx, "
        f"c0 = {w.sound_speed:.4g} m/s (derived), adaptive dt",
        "n_fluid": w.n_fluid,
        "steps": w.steps,
        "wall_s": wall,
        "front_error": front_error(np.array(t), np.array(z)),
    }


def run_splishsplash(peers: Path, venvs: Path, n_fluid: int, threads: int) -> dict:
    """SPlisHSPlasH's WCSPH row through the harness's script, in its virtualenv."""
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "front.csv"
        cmd = [
            str(venvs / "pysplishsplash" / "bin" / "python"),
            str(peers / "pysplishsplash_dambreak.py"),
            "--n-fluid",
            str(n_fluid),
            "--t-end",
            str(T_END),
            "--solver",
            "wcsph",
            "--threads",
            str(threads),
            "--csv",
            str(csv),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=600)
        rec = json.loads(out.stdout.strip().splitlines()[-1])
        front = np.loadtxt(csv, delimiter=",", skiprows=1)
    t = np.concatenate([[0.0], front[:, 0]])
    z = np.concatenate([[A], front[:, 1]])
    return {
        "code": f"SPlisHSPlasH {rec.get('version', '')} WCSPH (its scene, float32)",
        "n_fluid": rec["n_fluid"],
        "steps": rec["steps"],
        "wall_s": rec["wall_s"],
        "front_error": front_error(t, z),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peers-dir", default=os.environ.get("SLOSHY_PEERS_DIR"))
    ap.add_argument(
        "--venvs",
        default=os.environ.get("VENVS", str(Path(tempfile.gettempdir()) / "sloshy-peers/venvs")),
        help="where the harness's virtualenvs are (benches/peers.py creates them)",
    )
    ap.add_argument("--sizes", default="10000 2500 625", help="fluid particles, each run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--only-sloshy", action="store_true")
    args = ap.parse_args()
    if not args.only_sloshy and not args.peers_dir:
        ap.error("give --peers-dir (or SLOSHY_PEERS_DIR), or --only-sloshy")
    runs: dict[str, list[dict]] = {}
    settings = [("wcsph", "summation"), ("wcsph", "adami"), ("dfsph", "summation")]
    sizes = [int(n) for n in args.sizes.split()]
    for _ in range(args.repeats):
        for n in sizes:
            if not args.only_sloshy:
                r = run_splishsplash(Path(args.peers_dir), Path(args.venvs), n, args.threads)
                runs.setdefault((r["code"], n), []).append(r)
                print(json.dumps(r), file=sys.stderr)
            for solver, walls in settings:
                r = run_sloshy(n, solver, walls, args.threads)
                runs.setdefault((r["code"], n), []).append(r)
                print(json.dumps(r), file=sys.stderr)
    print(f"{args.threads} threads, {T_END} s simulated, medians of {args.repeats} runs (each")
    print("run's wall time listed):\n")
    print("| code and setting | fluid particles | steps | wall time (s) | front error (a) |")
    print("|---|---|---|---|---|")
    for (code, _), rs in runs.items():
        walls = " / ".join(f"{r['wall_s']:.2f}" for r in rs)
        med = statistics.median(r["wall_s"] for r in rs)
        print(
            f"| {code} | {rs[0]['n_fluid']} | {rs[0]['steps']} | **{med:.2f}** ({walls}) "
            f"| {statistics.median(r['front_error'] for r in rs):.3f} |"
        )
    print_equal_accuracy(runs)
    return 0


def print_equal_accuracy(runs: dict) -> None:
    """Time to a result of a given accuracy: for each SPlisHSPlasH run, the fastest sloshy run
    (any size and setting, medians) whose front is at least as close to the experiment."""
    med = {
        key: (
            rs[0]["n_fluid"],
            statistics.median(r["wall_s"] for r in rs),
            statistics.median(r["front_error"] for r in rs),
        )
        for key, rs in runs.items()
    }
    peers = [(k, v) for k, v in med.items() if k[0].startswith("SPlisHSPlasH")]
    ours = [(k, v) for k, v in med.items() if k[0].startswith("sloshy")]
    if not peers or not ours:
        return
    print("\nAt equal accuracy: the fastest sloshy run whose front error is at most each")
    print("SPlisHSPlasH run's (medians):\n")
    print("| SPlisHSPlasH run | error | wall (s) | fastest sloshy run as close | error | wall (s) "
          "| SPlisHSPlasH / sloshy |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for (code, _), (n, wall, err) in peers:
        fits = [(w, e, c, m) for (c, _), (m, w, e) in ours if e <= err]
        if not fits:
            print(f"| {code}, {n} | {err:.3f} | {wall:.2f} | none | - | - | - |")
            continue
        w, e, c, m = min(fits)
        print(f"| {code}, {n} | {err:.3f} | {wall:.2f} | {c}, {m} | {e:.3f} | {w:.2f} "
              f"| {wall / w:.1f}x |")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
