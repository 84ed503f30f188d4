"""The measured tables of docs/ are what scripts/bench_tables.py writes from bench/results."""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "bench_tables.py"
BLOCK = re.compile(r"<!-- BEGIN bench:([\w.-]+) -->\n.*?<!-- END bench:\1 -->", re.S)


def test_committed_docs_equal_what_the_committed_results_give():
    r = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_every_table_of_the_benchmarks_page_is_generated():
    """No markdown table outside a generated block: a typed table would go stale."""
    text = (ROOT / "docs" / "benchmarks.md").read_text()
    outside = BLOCK.sub("", text)
    typed = [line for line in outside.splitlines() if line.startswith("|")]
    assert typed == []
    assert len(BLOCK.findall(text)) >= 10


def _copy(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(ROOT / "bench" / "results", results)
    docs = tmp_path / "docs"
    docs.mkdir()
    shutil.copy(ROOT / "docs" / "benchmarks.md", docs)
    return results, docs


def test_a_changed_result_changes_the_page_and_check_says_stale(tmp_path):
    results, docs = _copy(tmp_path)
    d = json.loads((results / "readers.json").read_text())
    d["results"][0]["MB_per_s_cpu"] = 4321.4
    d["command"] = "python bench/bench_readers.py --frames 7"
    (results / "readers.json").write_text(json.dumps(d))
    args = [sys.executable, str(SCRIPT), "--results", str(results), "--docs", str(docs)]
    stale = subprocess.run(args + ["--check"], capture_output=True, text=True)
    assert stale.returncode == 1 and "benchmarks.md" in stale.stderr
    assert subprocess.run(args, capture_output=True, text=True).returncode == 0
    page = (docs / "benchmarks.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| shearcell | grains.txt"))
    assert row.split(" | ")[5] == "4321"          # the MB/s column, rounded as the script rounds
    assert "`python bench/bench_readers.py --frames 7`" in page
    assert subprocess.run(args + ["--check"], capture_output=True, text=True).returncode == 0
    # the rest of the page did not move
    old = (ROOT / "docs" / "benchmarks.md").read_text()
    assert BLOCK.sub("", page) == BLOCK.sub("", old)


def test_an_unknown_block_is_refused_by_name(tmp_path):
    results, docs = _copy(tmp_path)
    (docs / "x.md").write_text("<!-- BEGIN bench:nosuch -->\n<!-- END bench:nosuch -->\n")
    r = subprocess.run([sys.executable, str(SCRIPT), "--results", str(results), "--docs", str(docs)],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "nosuch" in r.stderr and "Traceback" not in r.stderr
