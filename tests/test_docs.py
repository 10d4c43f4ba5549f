"""The documentation states no number that a test does not check against its source.

README.md and docs/*.md quote results as tagged numbers (`**2.61 kg**<!--key-->`, checked against `paper/results.md`'s
json block) or as blocks generated from the committed files (`mpc_mass.paper.docs`); `docs/benchmarks.md` is generated
whole from `paper/bench.json`. Here: the committed pages are their generators' output, every tag matches, no other
digit is left in the prose, the links resolve, and the README stays a landing page whose quickstart CI runs.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mpc_mass.paper import docs
from mpc_mass.paper.bench_page import benchmarks_page
from mpc_mass.paper.results import TAG_PATTERN, check_tagged_numbers, tagged_numbers

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = docs.pages(ROOT)  # README.md, docs/*.md, paper/README.md
PROSE_PAGES = [README] + sorted((ROOT / "docs").glob("*.md"))  # the pages whose tags are checked
# the pages written by hand: no digit outside tags, generated blocks and code (benchmarks.md is generated whole)
HAND_PAGES = [p for p in PROSE_PAGES if p != ROOT / docs.BENCH_PAGE]
QUICKSTART = ('python3 -m venv .venv && .venv/bin/pip install -e ".[dev]" && .venv/bin/mpc-mass compare',
              ".venv/bin/python -m pytest -n 2")
FENCE = re.compile(r"^```.*?^```", re.DOTALL | re.MULTILINE)
INLINE_CODE = re.compile(r"`[^`\n]+`")
COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
LINK = re.compile(r"\[([^\]]*)\]\(([^)\s]+)\)")
DATE = re.compile(r"\b\d{4}-\d{2}-\d{2}\b")
# names and references that contain digits but state no quantity (each a regular expression)
NAMES = (r"ISO/TS 15066", r"Python 3\.11", r"LWR 4\+", r"Morel \(2019\)", r"Fig\. 2\b", r"eq\. \([234]\)",
         r"\bL1\b")


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _without_code(text: str) -> str:
    """Return a page without its fenced blocks and inline code (examples, file names, commands)."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def prose(text: str) -> str:
    """Return what a page states in words: no generated block, tag, comment, code or link target."""
    text = docs.BLOCK_PATTERN.sub("", text)
    text = TAG_PATTERN.sub("", text)
    text = COMMENT.sub("", _without_code(text))
    return LINK.sub(r"\1", text)


def stray_numbers(text: str) -> list[str]:
    """Return the digits a page's prose states outside tags, generated blocks, code and known names."""
    words = prose(text)
    for name in NAMES:
        words = re.sub(name, "", words)
    return [words[max(0, m.start() - 40):m.end() + 40].replace("\n", " ") for m in re.finditer(r"\d+", words)]


def test_the_committed_pages_are_their_generated_text():
    """`python -m mpc_mass.paper.docs` has nothing to rewrite: every block and the benchmark page are current."""
    expected = docs.expected_files(ROOT)
    assert set(PAGES) <= set(expected) and ROOT / docs.BENCH_PAGE in expected
    stale = [p.relative_to(ROOT).as_posix() for p, text in expected.items() if _read(p) != text]
    assert stale == [], f"out of date (run `python -m mpc_mass.paper.docs`): {stale}"


def test_the_benchmark_page_is_the_committed_json_rendered():
    result = json.loads(_read(ROOT / docs.BENCH_JSON))
    counts = json.loads(_read(ROOT / docs.BENCH_COUNTS_JSON))
    page = _read(ROOT / docs.BENCH_PAGE)
    assert page == benchmarks_page(result, counts)
    m = result["machine"]
    assert f"{m['date_utc']} UTC on {m['cpu']}" in page  # its date and CPU come from the JSON


def test_every_fragment_is_used_and_every_block_has_a_fragment():
    used = [name for page in PAGES for _, name, _ in docs.blocks(_read(page))]
    assert set(used) == set(docs.FRAGMENTS), set(docs.FRAGMENTS) ^ set(used)


def test_a_stale_or_unknown_block_is_rewritten_or_refused(tmp_path):
    stale = "a\n<!-- table:scenarios:begin -->\nstale text\n<!-- table:scenarios:end -->\nb\n"
    fresh = docs.render_blocks(stale, ROOT)
    assert "stale text" not in fresh and "`paper-circle`" in fresh and fresh.startswith("a\n") and fresh.endswith("b\n")
    assert docs.render_blocks(fresh, ROOT) == fresh
    with pytest.raises(KeyError, match="no fragment 'nothing'"):
        docs.render_blocks("<!-- text:nothing:begin -->\n<!-- text:nothing:end -->", ROOT)


@pytest.mark.parametrize("page", PROSE_PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_tagged_numbers_are_those_of_the_committed_results(page):
    """Every `**<number> <unit>**<!--key-->` of a page is results.md's value, and no bold number is untagged."""
    results = _read(ROOT / "paper" / "results.md")
    text = _without_code(_read(page))
    assert check_tagged_numbers(text, results) == []


def test_the_prose_quotes_results_by_tags():
    assert sum(len(tagged_numbers(_without_code(_read(p)))) for p in PROSE_PAGES) >= 60


@pytest.mark.parametrize("page", HAND_PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_number_in_the_prose_is_left_unchecked(page):
    """A digit outside tags, generated blocks and code is a number no test checks: tag it or generate it."""
    assert stray_numbers(_read(page)) == []


def test_stray_numbers_are_found():
    text = ("It took **3 min**<!--x--> and 4 min; `5 s` in code, ISO/TS 15066 by name.\n"
            "<!-- text:t:begin -->\n6 kg\n<!-- text:t:end -->\n```\n7\n```\n[eq. 8](page.md)\n")
    found = stray_numbers(text)
    assert len(found) == 2 and "4 min" in found[0] and "eq. 8" in found[1]


def _anchors(page: Path) -> set[str]:
    """Return the GitHub anchors of a markdown page's headings."""
    out = set()
    for line in _read(page).splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_links_between_the_pages_resolve(page):
    """Every relative link (outside code) names an existing file, and an anchor a heading of its page."""
    broken = []
    for _, target in LINK.findall(_without_code(_read(page))):
        if re.match(r"[a-z]+://", target) or target.startswith("mailto:"):
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            broken.append(target)
        elif anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
            broken.append(target)
    assert broken == []


def test_the_readme_links_every_docs_page():
    linked = {(README.parent / t).resolve() for _, t in LINK.findall(_read(README))}
    assert set((ROOT / "docs").glob("*.md")) <= linked


def test_the_readme_is_a_landing_page():
    text = _read(README)
    assert len(text) <= 15_000, len(text)
    assert len(DATE.findall(text)) <= 3, DATE.findall(text)
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    for needed in ("## Requirements", "## Quickstart", "## Reading the table", "## Where the output goes",
                   "## The first hour", "## Documentation", "## Layout"):
        assert needed in headings, needed


def test_the_quickstart_is_the_two_commands_ci_runs():
    """The Quickstart's fenced block is exactly the install-and-run line and the test line, and `.ci/run` runs both."""
    text = _read(README)
    section = text[text.index("## Quickstart"):text.index("\n## ", text.index("## Quickstart"))]
    block = re.search(r"```bash\n(.*?)```", section, re.DOTALL).group(1)
    assert tuple(block.strip().splitlines()) == QUICKSTART
    ci = _read(ROOT / ".ci" / "run")
    assert 'python3 -m venv .venv && .venv/bin/pip install -e ".[dev]"' in ci and QUICKSTART[1] in ci


def test_the_python_requirement_is_the_packages():
    project = tomllib.loads(_read(ROOT / "pyproject.toml"))["project"]
    assert project["requires-python"] == ">=3.11" and "Python 3.11 or newer" in _read(README)


def test_the_compare_table_block_is_comparisons_output():
    """The committed run's table: a header line, a blank line, then `compare_table_text`'s header, rule and rows."""
    from mpc_mass.compare_cli import compare_table_text

    rows = docs.read_summary(ROOT / docs.COMPARE_RUN)
    block = docs.compare_table(ROOT)
    table = compare_table_text(rows)
    assert table in block and len(table.splitlines()) == 2 + len(rows)
    assert block.startswith("```text\nlwr4plus / paper-circle, ")


def _disk_usage_gib(path: Path) -> float:
    """Return what `du -sk` says a folder takes (GiB), or the sum of its files' sizes without `du`."""
    du = shutil.which("du")
    if du:
        return int(subprocess.run([du, "-sk", str(path)], capture_output=True, text=True, check=True)
                   .stdout.split()[0]) / 2**20
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink()) / 2**30


@pytest.mark.skipif(sys.prefix == sys.base_prefix, reason="not running in a virtual environment")
def test_the_stated_environment_size_is_this_environments():
    """The README's environment size is the running virtual environment's (as `du -sh .venv` gives it), within a
    quarter below and a half above: the quickstart's editable install with the dev extra, packages moving between
    releases (an environment with much more installed fails: the stated size is not for it)."""
    size_gb = _disk_usage_gib(Path(sys.prefix))
    assert 0.75 * docs.ENVIRONMENT_GB <= size_gb <= 1.5 * docs.ENVIRONMENT_GB, size_gb


@pytest.mark.slow
def test_the_stated_log_size_per_tick_is_a_short_runs(tmp_path):
    """The per-tick log size the README's output size is computed from is a 2 s `compare` run's, within 25 % (Parquet
    compresses a longer log a little better)."""
    from mpc_mass.compare import CompareRequest, run_compare

    ticks = 2000
    run_compare(CompareRequest(formulations=("fixed", "nullspace_gradient"), duration_s=ticks / 1000, oracle=False,
                               out=str(tmp_path), workers=1), echo=lambda _: None)
    per_tick = sum((tmp_path / "logs" / f"{n}.parquet").stat().st_size for n in ("fixed", "nullspace_gradient")) / (
        2 * ticks)
    assert 0.75 * docs.LOG_BYTES_PER_TICK <= per_tick <= 1.25 * docs.LOG_BYTES_PER_TICK, per_tick


def test_the_sources_the_blocks_quote_are_committed():
    for folder in (docs.COMPARE_RUN, *docs.MOVING_RUNS.values()):
        assert (ROOT / folder / "summary.csv").is_file(), folder
    for name in docs.TUNINGS:
        assert (ROOT / "paper" / "sweeps" / name / "tune.json").is_file(), name
    assert tomllib.loads(_read(ROOT / "pyproject.toml"))  # the project file the requirement is read from
