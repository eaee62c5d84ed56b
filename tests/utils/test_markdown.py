"""The markdown table writer and checker, and the checker run over the reports the repo ships."""

from __future__ import annotations

from pathlib import Path

import pytest

from poseaug_stream.utils.markdown import escape_cell, find_tables, split_row, table_lines, table_problems

REPO = Path(__file__).resolve().parents[2]


def test_split_row_follows_gfm():
    assert split_row("| a | b |") == ["a", "b"]
    assert split_row("a | b") == ["a", "b"]
    assert split_row(r"| mean \|acc\| | `x \| y` |") == [r"mean \|acc\|", r"`x \| y`"]
    assert split_row("| mean |acc| pelvis |") == ["mean", "acc", "pelvis"]
    assert split_row("| a | |") == ["a", ""]


def test_the_demo_header_that_did_not_render_is_caught():
    text = ("intro\n\n| kind | mean |acc| pelvis (m/s^2) | max |acc| left forearm (m/s^2) |\n|---|---|---|\n"
            "| walk | 9.58 | 20.22 |\n")
    (table,) = find_tables(text)
    assert table.line == 3 and len(table.header) == 7 and table.delimiter_cells == 3
    problems = table_problems(text, "summary.md")
    assert problems == ["summary.md:3: header has 7 cells, the delimiter row 3 (the table does not render; "
                        "escape '|' in cells as '\\|')", "summary.md:5: row has 3 cells, the header 7"]


def test_written_tables_are_clean_and_keep_their_text():
    lines = table_lines(["kind", "mean |acc| (m/s²)"], [["walk", 9.58], ["a|b", "two\nlines"]])
    text = "\n".join(["# t", "", *lines, "", "after"])
    assert table_problems(text) == []
    (table,) = find_tables(text)
    assert table.header == ["kind", r"mean \|acc\| (m/s²)"]
    assert table.rows == [["walk", "9.58"], [r"a\|b", "two lines"]]
    assert escape_cell("x|y") == r"x\|y"
    with pytest.raises(ValueError, match="row 0 has 1 cells, the header 2"):
        table_lines(["a", "b"], [["only"]])


def test_rows_end_at_a_blank_line_and_code_fences_are_not_tables():
    text = ("| a | b |\n|:--|--:|\n| 1 | 2 |\n| 3 |\n\n| not | a row of it |\n\n"
            "```\n| x | y | z |\n|---|---|\n```\n")
    tables = find_tables(text)
    assert [t.line for t in tables] == [1]
    assert table_problems(text, "f.md") == ["f.md:4: row has 1 cells, the header 2"]


def _shipped_reports() -> list[Path]:
    return sorted([*REPO.glob("benchmarks/results/*/results.md"), REPO / "BENCHMARKS.md"])


@pytest.mark.parametrize("path", _shipped_reports(), ids=lambda p: str(p.relative_to(REPO)))
def test_generated_reports_in_the_repo_render(path):
    if not path.is_file():
        pytest.skip(f"{path.name} not present")
    text = path.read_text(encoding="utf-8")
    assert find_tables(text), f"{path} has no table"
    assert table_problems(text, str(path.relative_to(REPO))) == []


def test_replace_generated_keeps_what_is_around_the_markers():
    from poseaug_stream.utils.markdown import GENERATED_BEGIN, GENERATED_END, generated_block, replace_generated

    text = f"intro\n{GENERATED_BEGIN}\nold\n{GENERATED_END}\noutro\n"
    new = replace_generated(text, "| a |\n|---|\n| 1 |\n")
    assert new == f"intro\n{GENERATED_BEGIN}\n| a |\n|---|\n| 1 |\n{GENERATED_END}\noutro\n"
    assert generated_block(new) == "| a |\n|---|\n| 1 |"
    assert replace_generated("no markers", "x") is None and generated_block(f"{GENERATED_END} {GENERATED_BEGIN}") is None
