"""The README's quickstart table is `mpc-mass compare`'s table of the committed paper run
(`paper/figures/compare/summary.csv`), line by line."""

from __future__ import annotations

import csv
from pathlib import Path

from mpc_mass.compare_cli import compare_table_text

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


def test_readme_quickstart_prose_quotes_the_committed_run():
    """Which formulations met their declared latency in the committed run, and the reduced RTI's share of the full
    RTI's compute (the nearest of a fifth, a quarter, a third), as the quickstart says."""
    rows = {r["formulation"]: r for r in summary_rows()}
    late = sorted(name for name, r in rows.items() if r["realtime_ok"] is False)
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    if late:
        listed = ", ".join(f"`{n}`" for n in late[:-1]) + f" and `{late[-1]}` did not" if len(late) > 1 else (
            f"`{late[0]}` did not")
        words = {3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine"}
        assert f"two cores) {listed}" in readme and f"the {words[len(rows) - len(late)]} others did" in readme
    else:
        assert "two cores) every formulation met it" in readme
    share = rows["mpc_rti_fast"]["generator_time_median_ms"] / rows["mpc_rti"]["generator_time_median_ms"]
    fraction = min({"a fifth": 1 / 5, "a quarter": 1 / 4, "a third": 1 / 3}.items(), key=lambda kv: abs(kv[1] - share))
    assert f"at about {fraction[0]} of its compute" in readme, share


def test_readme_quotes_mpc_fasts_solves_stopped_at_the_iteration_cap():
    """The formulation table's count of `mpc_fast`'s solves that stopped at the cap is the committed run's."""
    row = {r["formulation"]: r for r in summary_rows()}["mpc_fast"]
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    caps, calls = int(float(row["mpc_iteration_caps"])), int(float(row["generator_calls"]))
    assert f"({caps} of the quickstart run's {calls} solves stop at that cap: `mpc_iteration_caps`)" in text
