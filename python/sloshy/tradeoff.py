"""The speed/accuracy trade, measured: a grid of settings over the validation cases.

Every choice that trades speed for accuracy (solver, kernel, precision, time step, viscosity
form, wall condition, resolution) is run on the validation cases of :mod:`sloshy.validation`,
and each run is scored against the case's reference (analytical or experimental) and timed::

    from sloshy import tradeoff
    rows = tradeoff.run("runs/tradeoff")   # the default grid; resumes where it stopped
    print(tradeoff.markdown(rows))

``sloshy tradeoff`` does the same from the command line. The output folder gets
``results.jsonl`` (one line per finished run, appended as it finishes: an interrupted sweep
continues from there), ``table.csv``, ``table.md`` (per case: error, wall time, steps,
particles, largest density error per setting; and the advice: which setting to pick for which
error budget) and ``pareto.png`` (error against wall time per case, the Pareto front drawn).

A setting is a dict of SphWorld arguments that override the case's own (see
:func:`sloshy.validation.cases.settings`): with ``kernel``, h is rescaled to the kernel's usual
ratio to the spacing; with ``time_step="adaptive"``, the case's fixed dt becomes a cap 50 times
larger and the stability conditions choose each step.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import json
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

from . import __version__
from ._core import PreflightError, PreflightWarning
from .progress import Progress
from .validation import cases as _cases

#: name -> (SphWorld overrides, what it is).
SETTINGS: dict[str, tuple[dict[str, Any], str]] = {
    "wcsph": (
        {},
        "the cases' own setup: WCSPH, cubic spline, f64, fixed dt h / (4 c0), Adami walls",
    ),
    "wcsph-f32": ({"precision": "f32"}, "the same in single precision"),
    "wcsph-adaptive": (
        {"time_step": "adaptive"},
        "adaptive dt (0.4 h / (c0 + |v|), 0.125 h^2 / nu, 0.25 sqrt(h / |a|))",
    ),
    "wcsph-wendland": ({"kernel": "wendland_c2"}, "Wendland C2 kernel, h = 1.5 dx"),
    "wcsph-quintic": ({"kernel": "quintic_spline"}, "quintic spline, h = dx (support 3 dx)"),
    "wcsph-seed-viscosity": ({"viscosity_form": "seed"}, "the seed's viscosity, rho_ij = rho_j"),
    "wcsph-summation-walls": ({"wall_model": "summation"}, "the seed's summation walls"),
    "delta-sph": (
        {"solver": "delta_sph"},
        "delta-SPH: continuity + density diffusion 0.1 (Molteni & Colagrossi's; the default)",
    ),
    "delta-sph-0.2": (
        {"solver": "delta_sph", "density_diffusion": 0.2},
        "delta-SPH with twice the diffusion, 0.2",
    ),
    "dfsph": (
        {"solver": "dfsph", "time_step": "adaptive"},
        "DFSPH, density tolerance 0.1 %, adaptive dt from the flow speed",
    ),
}

#: The validation cases of the default grid (see sloshy.validation.CASES).
CASES = ("hydrostatic", "dam_break_square", "poiseuille", "couette", "cavity_re100", "taylor_green")

#: "coarse" and "fine" are each case's two validation resolutions.
RESOLUTIONS = ("coarse", "fine")

COLUMNS = (
    "case", "label", "setting", "resolution", "particles", "steps", "wall_s", "error",
    "max_density_error", "metric", "status", "message", "warnings",
)  # fmt: skip


@functools.cache
def build() -> str:
    """The build the numbers come from: the version and the first 16 hex digits of the
    SHA-256 of the compiled core (any change of the Rust code is a new build)."""
    from . import _core

    digest = hashlib.sha256(Path(_core.__file__).read_bytes()).hexdigest()[:16]
    return f"{__version__}+{digest}"


def _key(case: str, level: str, setting: str, overrides: dict[str, Any]) -> str:
    """What identifies a run in the cache: a changed setting, or another build of the core,
    is a new run (a cached row of an older build is not reused)."""
    return json.dumps([case, level, setting, overrides, build()], sort_keys=True)


def machine() -> dict[str, Any]:
    """The machine and build the numbers come from."""
    return {
        "sloshy": __version__,
        "build": build(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "threads": "all (rayon default pool)",
    }


def run_one(case: str, level: str, setting: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """Runs one case at one resolution level with one setting; never raises (a failure, e.g.
    a DivergenceError, becomes the row's status and message)."""
    fn, coarse, fine = _cases.CASES[case]
    resolution = coarse if level == "coarse" else fine
    row: dict[str, Any] = {
        "key": _key(case, level, setting, overrides),
        "case": case,
        "label": case,
        "setting": setting,
        "level": level,
        "resolution": resolution,
        "overrides": overrides,
    }
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # preflight="error": a setting the library refuses for a case is refused before
            # its first step, with the finding as the reason, rather than run and timed
            with _cases.settings(**{"preflight": "error", **overrides}):
                r = fn(resolution=resolution)
            row.update(
                label=r.label,
                particles=r.n_fluid,
                steps=r.steps,
                wall_s=r.wall_time,
                error=r.error,
                max_density_error=r.max_density_error,
                metric=r.metric,
                status="ok",
                message="",
            )
        except PreflightError as e:  # refused up front: the reason is the finding
            row.update(
                particles=0,
                steps=0,
                wall_s=0.0,
                error=math.nan,
                max_density_error=math.nan,
                metric="",
                status="refused",
                message="; ".join(f"{code}: {msg}" for code, msg in e.findings),
            )
        except Exception as e:  # a failed run is a result too
            row.update(
                particles=0,
                steps=0,
                wall_s=time.perf_counter() - start,
                error=math.nan,
                max_density_error=math.nan,
                metric="",
                status="failed",
                message=f"{type(e).__name__}: {e}",
            )
    codes = {str(w.message).split(":", 1)[0] for w in caught if w.category is PreflightWarning}
    row["warnings"] = "; ".join(sorted(codes))
    return row


def load(out: str | Path) -> list[dict[str, Any]]:
    """The rows cached in `out`/results.jsonl (a truncated last line is ignored)."""
    path = Path(out) / "results.jsonl"
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a line cut short by an interrupted write
    return rows


def grid(
    cases: Iterable[str] | None = None,
    settings: Iterable[str] | None = None,
    resolutions: Iterable[str] = RESOLUTIONS,
) -> list[tuple[str, str, str, dict[str, Any]]]:
    """The (case, level, setting, overrides) runs of a sweep, checked."""
    cases = list(cases or CASES)
    names = list(settings or SETTINGS)
    levels = list(resolutions)
    for c in cases:
        if c not in _cases.CASES:
            raise ValueError(f"cases: unknown case {c!r}; known: {', '.join(_cases.CASES)}")
    for s in names:
        if s not in SETTINGS:
            raise ValueError(f"settings: unknown setting {s!r}; known: {', '.join(SETTINGS)}")
    for lv in levels:
        if lv not in RESOLUTIONS:
            raise ValueError(f"resolutions: must be 'coarse' or 'fine', got {lv!r}")
    return [(c, lv, s, SETTINGS[s][0]) for c in cases for lv in levels for s in names]


def run(
    out: str | Path = "runs/tradeoff",
    cases: Iterable[str] | None = None,
    settings: Iterable[str] | None = None,
    resolutions: Iterable[str] = RESOLUTIONS,
    fresh: bool = False,
    progress: TextIO | bool | None = True,
) -> list[dict[str, Any]]:
    """Runs the grid (cases x resolutions x settings), skipping runs already in
    `out`/results.jsonl (unless `fresh`), and writes the table, the markdown summary and the
    Pareto plot. Returns the rows in grid order. Progress (one line per run, with an estimate
    of the time left) goes to `progress`: a stream, True (stderr) or None/False (silent)."""
    if progress is True:
        progress = sys.stderr
    elif progress is False:
        progress = None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache = out / "results.jsonl"
    if fresh and cache.exists():
        cache.unlink()
    cached = load(out)
    this_build = [r for r in cached if json.loads(r["key"])[-1:] == [build()]]
    if len(this_build) < len(cached):
        # rows of another build are not reused: keep the cache to this build's
        tmp = cache.with_name(cache.name + ".tmp")
        tmp.write_text("".join(json.dumps(r, default=float) + "\n" for r in this_build))
        tmp.replace(cache)
    done = {r["key"]: r for r in this_build}
    todo = grid(cases, settings, resolutions)
    (out / "machine.json").write_text(json.dumps(machine(), indent=2) + "\n")
    rows = []
    ran = 0
    remaining = sum(_key(*t) not in done for t in todo)
    if progress and len(todo) > remaining:
        print(
            f"tradeoff: {len(todo) - remaining} of {len(todo)} runs cached in {cache}",
            file=progress,
        )
    # the ETA counts the runs this call makes (cached ones cost nothing)
    bar = Progress(remaining, file=progress) if progress else None
    for k, (case, level, setting, overrides) in enumerate(todo, 1):
        key = _key(case, level, setting, overrides)
        if key in done:
            rows.append(done[key])
            continue
        row = run_one(case, level, setting, overrides)
        with cache.open("a") as f:
            f.write(json.dumps(row, default=float) + "\n")
            f.flush()
            os.fsync(f.fileno())
        done[key] = row
        rows.append(row)
        ran += 1
        if bar is not None:
            result = (
                f"error {row['error']:.4g}, {row['wall_s']:.2f} s, {row['steps']} steps"
                if row["status"] == "ok"
                else row["message"][:80]
            )
            bar.update(
                ran, f"[{k}/{len(todo)}] {case} {level} ({row['resolution']}) {setting}: {result}"
            )
    if bar is not None:
        bar.close()
    write_csv(rows, out / "table.csv")
    (out / "table.md").write_text(markdown(rows, machine()))
    try:
        pareto(rows, out / "pareto.png")
    except ImportError:  # matplotlib is optional
        if progress:
            print("tradeoff: matplotlib is not installed; no pareto.png", file=progress)
    return rows


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """The rows as CSV, one per run."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return path


#: A run joins the front only if it beats the error of every faster run by this factor: one
#: run per setting on a shared machine cannot rank errors within a few per cent, nor wall
#: times within ~10 %.
FRONT_MARGIN = 0.95


def _front(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The Pareto front of finished rows: each is more accurate, by more than 5 %, than every
    faster row; sorted by wall time. Ties on wall time (within 10 %) go to the more
    accurate."""
    ok = sorted(
        (r for r in rows if r["status"] == "ok" and math.isfinite(r["error"])),
        key=lambda r: (r["wall_s"], r["error"]),
    )
    front: list[dict[str, Any]] = []
    for r in ok:
        if front and r["wall_s"] <= 1.1 * front[-1]["wall_s"] and r["error"] < front[-1]["error"]:
            front[-1] = r  # as fast, within the noise, and more accurate
        elif not front or r["error"] < FRONT_MARGIN * front[-1]["error"]:
            front.append(r)
    # a replacement may have made an earlier point no longer an improvement
    out: list[dict[str, Any]] = []
    for r in front:
        if not out or r["error"] < FRONT_MARGIN * out[-1]["error"]:
            out.append(r)
    return out


def advice(rows: list[dict[str, Any]]) -> dict[str, str]:
    """Per case, one sentence: which setting (and resolution) to pick for which error budget,
    read off the Pareto front."""
    out = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        front = _front([r for r in rows if r["case"] == case])
        if not front:
            out[case] = "no setting finished."
            continue

        def name(r: dict[str, Any]) -> str:
            return f"{r['setting']} at resolution {r['resolution']} ({r['wall_s']:.2f} s)"

        parts = [f"an error of {front[0]['error']:.3g}: {name(front[0])}"]
        parts += [f"{r['error']:.3g}: {name(r)}" for r in front[1:]]
        out[case] = "for " + "; ".join(parts) + "."
    return out


def summary(rows: list[dict[str, Any]], level: str = "fine") -> str:
    """A compact markdown table: one row per setting, one column per case, each cell
    "error / wall s" at resolution `level` ("failed" for a run that failed)."""
    sub = [r for r in rows if r["level"] == level]
    case_names = list(dict.fromkeys(r["case"] for r in sub))
    names = list(dict.fromkeys(r["setting"] for r in sub))
    cell = {(r["setting"], r["case"]): r for r in sub}
    res = {c: next(r["resolution"] for r in sub if r["case"] == c) for c in case_names}
    head = "| setting | " + " | ".join(f"{c} ({res[c]})" for c in case_names) + " |"
    lines = [head, "|---" * (len(case_names) + 1) + "|"]
    for n in names:
        cells = []
        for c in case_names:
            r = cell.get((n, c))
            if r is None:
                cells.append("")
            elif r["status"] != "ok":
                cells.append(r["status"])  # failed, or refused up front
            else:
                cells.append(f"{r['error']:.3g} / {r['wall_s']:.2f} s")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown(rows: list[dict[str, Any]], machine_info: dict[str, Any] | None = None) -> str:
    """The table, per case, sorted by wall time, with the advice for each case."""
    lines = ["# Speed/accuracy trade-off", ""]
    if machine_info:
        lines += [
            "Machine: " + ", ".join(f"{k} {v}" for k, v in machine_info.items()) + ".",
            "",
        ]
    used = list(dict.fromkeys(r["setting"] for r in rows))
    lines += ["Settings:", ""]
    lines += [f"- `{n}`: {SETTINGS[n][1]}" for n in used if n in SETTINGS]
    for level in RESOLUTIONS:
        if any(r["level"] == level for r in rows):
            lines += ["", f"Error / wall time, {level} resolution:", "", summary(rows, level)]
    tips = advice(rows)
    for case in dict.fromkeys(r["case"] for r in rows):
        sub = sorted((r for r in rows if r["case"] == case), key=lambda r: r["wall_s"])
        metric = next((r["metric"] for r in sub if r.get("metric")), "")
        label = next((r["label"] for r in sub if r["status"] == "ok"), case)
        lines += ["", f"## {label}", "", f"Error: {metric}. Pick {tips[case]}", ""]
        lines += [
            "| setting | resolution | particles | steps | wall s | error | max density error |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in sub:
            if r["status"] == "ok":
                lines.append(
                    f"| {r['setting']} | {r['resolution']} | {r['particles']} | {r['steps']} | "
                    f"{r['wall_s']:.2f} | {r['error']:.4g} | {r['max_density_error']:.2%} |"
                )
            else:
                lines.append(
                    f"| {r['setting']} | {r['resolution']} | | | {r['wall_s']:.2f} | "
                    f"{r['status']}: {r['message'][:60]} | |"
                )
    return "\n".join(lines) + "\n"


def pareto(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Error against wall time per case (log-log), one marker per setting, filled for the
    fine resolution, the Pareto front as a line."""
    import matplotlib
    import matplotlib.ticker
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    case_names = list(dict.fromkeys(r["case"] for r in rows))
    ncols = min(3, len(case_names))
    nrows = math.ceil(len(case_names) / ncols)
    # a Figure with its own Agg canvas: the caller's backend and pyplot's figures are untouched
    fig = Figure(figsize=(5 * ncols, 4 * nrows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    names = list(dict.fromkeys(r["setting"] for r in rows))
    markers = "osD^v<>pPX*h"
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    labelled: set[str] = set()
    for ax, case in zip(axes.flat, case_names, strict=False):
        sub = [r for r in rows if r["case"] == case and r["status"] == "ok"]
        for i, name in enumerate(names):
            for level, fill in (("coarse", "none"), ("fine", colors[i % len(colors)])):
                pts = [r for r in sub if r["setting"] == name and r["level"] == level]
                if pts:
                    ax.scatter(
                        [r["wall_s"] for r in pts],
                        [max(r["error"], 1e-12) for r in pts],
                        marker=markers[i % len(markers)],
                        facecolors=fill,
                        edgecolors=colors[i % len(colors)],
                        s=45,
                        label=None if name in labelled else name,
                    )
                    labelled.add(name)
        front = _front(sub)
        if front:
            ax.step(
                [r["wall_s"] for r in front],
                [max(r["error"], 1e-12) for r in front],
                where="post",
                color="k",
                ls="--",
                lw=0.8,
                zorder=0,
            )
        failed = [r for r in rows if r["case"] == case and r["status"] != "ok"]
        if failed:
            ax.text(
                0.02,
                0.02,
                ", ".join(f"{r['setting']} ({r['resolution']}) {r['status']}" for r in failed),
                transform=ax.transAxes,
                fontsize=7,
                color="0.3",
            )
        label = next((r["label"] for r in sub), case)
        ax.set(xscale="log", yscale="log", xlabel="wall time (s)", ylabel="error", title=label)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(case_names) :]:
        ax.axis("off")
    handles, labels = [], []
    for ax in axes.flat:
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    if labels:
        fig.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), frameon=False)
    fig.suptitle("error against wall time (open: coarse, filled: fine; dashed: Pareto front)")
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    fig.savefig(path, dpi=110)
    return path
