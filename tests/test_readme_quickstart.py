"""The README's quickstart table is `mpc-mass compare`'s table of the committed paper run
(`paper/figures/compare/summary.csv`), line by line."""

from __future__ import annotations

import csv
from pathlib import Path

from mpc_mass.cli import compare_table_text

ROOT = Path(__file__).resolve().parents[1]


def _value(text: str):
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def summary_rows() -> list[dict]:
    with open(ROOT / "paper" / "figures" / "compare" / "summary.csv", newline="") as fh:
        return [{k: _value(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def test_readme_quickstart_table_is_the_committed_paper_run():
    table = compare_table_text(summary_rows())
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert table in readme
    assert len(table.splitlines()) == 2 + len(summary_rows())
