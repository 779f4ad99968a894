"""docs/quality.md is the output of ``envlights bench quality --markdown``, made by the code that prints the tables."""
import json
import re
from pathlib import Path

from envlights.bench import format_quality, format_ratios, format_targets
from envlights.cli import main

DOCS = Path(__file__).parents[1] / "docs"


def _text(text: str) -> str:
    """The lines of ``text`` that are not blank (the page puts a blank line before each table)."""
    return "\n".join(line for line in text.splitlines() if line.strip())


def test_markdown_page_holds_exactly_what_the_command_printed(small_exr, tmp_path, capsys):
    md = tmp_path / "q.md"
    assert main(["bench", "quality", str(small_exr), "-n", "2,4", "--methods", "median-cut,progressive",
                 "--no-lights", "--markdown", str(md), "--json", str(tmp_path / "q.json")]) == 0
    printed = capsys.readouterr().out.rstrip()
    page = md.read_text()
    assert _text(page).endswith(_text(printed))
    assert f"--markdown {md}" in page and page.startswith("# Accuracy -- `envlights bench quality`")
    # and the tables come from the results the --json holds
    results = json.loads((tmp_path / "q.json").read_text())
    assert _text(format_quality(results)) in _text(page)


def test_a_bad_markdown_name_is_refused_before_any_work(small_exr, tmp_path, capsys):
    assert main(["bench", "quality", str(small_exr), "-n", "2", "--methods", "median-cut", "--no-lights",
                 "--markdown", str(tmp_path / "q.txt")]) == 2
    assert "q.txt" in capsys.readouterr().err and not (tmp_path / "q.txt").exists()


def test_docs_quality_md_is_the_bench_output_of_docs_quality_json():
    """The page in the repository was generated (not edited): its tables are format_*(docs/quality.json)."""
    page = (DOCS / "quality.md").read_text()
    results = json.loads((DOCS / "quality.json").read_text())
    assert re.search(r"^envlights bench quality .*--markdown docs/quality\.md", page, re.M)
    for table in (format_quality(results), format_targets(results), format_ratios(results)):
        assert table and _text(table) in _text(page)


def test_bench_start_times_every_command(tmp_path, capsys):
    """The start-up bench runs every --help in a fresh process (what it measures is not asserted: no timed tests)."""
    from envlights.cli import build_parser
    from envlights.cli._bench_pages import start_commands

    js = tmp_path / "start.json"
    assert main(["bench", "start", "--repeat", "1", "--json", str(js)]) == 0
    rows = json.loads(js.read_text())["rows"]
    names = {r["command"] for r in rows}
    assert names == {" ".join(["envlights", *c, "--help"]) for c in start_commands(build_parser())}
    assert {"envlights bench video --help", "envlights bench batch --help", "envlights composite --help"} <= names
    assert all(0 < r["best_s"] <= r["median_s"] and r["ok"] == (r["best_s"] <= 0.3) for r in rows)
    assert all(0 < r["cpu_s"] and r["ok_cpu"] == (r["cpu_s"] <= 0.3) for r in rows)
    out = capsys.readouterr().out
    assert "| `envlights sample --help` |" in out and "floor 0.3 s, CPU time: " in out
