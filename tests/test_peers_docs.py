"""benches/peers.py writes its tables into the docs between markers, and its ratio table
divides sloshy's median rate by each peer's."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _peers():
    spec = importlib.util.spec_from_file_location("peers", ROOT / "benches" / "peers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _results(path: Path) -> Path:
    rows = [
        # sloshy: 9, 10, 11 M/s at ~20k (median 10); the peer: 2 and 3 M/s (median 2.5)
        *(
            {
                "peer": "sloshy",
                "solver": "WCSPH, f64",
                "n_fluid": 19881,
                "particle_steps_per_s": r,
                "ts": "2026-12-15T10:00:00",
            }
            for r in (9e6, 10e6, 11e6)
        ),
        *(
            {
                "peer": "other",
                "solver": "WCSPH",
                "n_fluid": 20000,
                "particle_steps_per_s": r,
                "ts": "2026-12-14T09:00:00",
            }
            for r in (2e6, 3e6)
        ),
        {"peer": "other", "solver": "WCSPH", "n_fluid": 80000, "error": "timeout"},
    ]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_ratio_table_uses_medians_per_size(tmp_path):
    peers = _peers()
    table = peers.ratios_table(_results(tmp_path / "r.jsonl"))
    assert "| f64 | other: WCSPH |  | 4.0x |  |" in table


def test_tables_replace_only_the_marked_block(tmp_path):
    peers = _peers()
    results = _results(tmp_path / "results_x.jsonl")
    docs = tmp_path / "docs"
    docs.mkdir()
    doc = docs / "performance.md"
    before, after = "# Performance\n\ntext before\n\n", "\n\ntext after\n"
    doc.write_text(before + f"{peers.BEGIN}\nold table\n{peers.END}" + after)
    peers.write_docs(doc, results, "| new | table |", "python3 benches/peers.py --docs x")
    text = doc.read_text()
    assert text.startswith(before) and text.endswith(after)
    assert "old table" not in text and "| new | table |" in text
    assert "from the run of 2026-12-14" in text  # the run's first day
    assert (docs / "bench" / "results_x.jsonl").read_text() == results.read_text()
    # once more: the block is replaced again, not added
    peers.write_docs(doc, results, "| newer |", "cmd")
    assert doc.read_text().count(peers.BEGIN) == 1 and "| new | table |" not in doc.read_text()


def test_a_doc_without_markers_is_refused(tmp_path):
    peers = _peers()
    doc = tmp_path / "performance.md"
    doc.write_text("no markers here\n")
    with pytest.raises(SystemExit, match="peers-table:begin"):
        peers.write_docs(doc, _results(tmp_path / "r.jsonl"), "| t |", "cmd")
    assert doc.read_text() == "no markers here\n"
