"""GitHub-flavoured markdown tables: write them with escaped cells, and check generated reports.

GFM renders a table only when the header row has as many cells as the delimiter row under it
(``|---|---|``); cells are split at every ``|`` that is not escaped as ``\\|`` (inside code
spans too), so a header such as ``mean |acc| pelvis`` silently adds cells and the whole table
becomes a paragraph of pipes. :func:`table_lines` escapes cells, :func:`table_problems` finds
the tables of a document and names every row whose cell count differs from its header's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable

# A delimiter row: optional outer pipes, cells of dashes with optional alignment colons.
_DELIMITER_CELL = re.compile(r"^\s*:?-+:?\s*$")
_FENCE = re.compile(r"^\s{0,3}(```|~~~)")
_UNESCAPED_PIPE = re.compile(r"(?<!\\)\|")


@dataclass(frozen=True)
class MarkdownTable:
    """A table found in a document: ``line`` is the 1-based line of its header row; ``header``
    and each of ``rows`` are the cell texts (stripped, escapes kept); ``delimiter_cells`` the
    cell count of the delimiter row."""

    line: int
    header: list[str]
    delimiter_cells: int
    rows: list[list[str]]


def escape_cell(value: object) -> str:
    """A table cell's text: ``|`` escaped, line breaks turned into spaces (a row is one line)."""
    return " ".join(str(value).splitlines()).replace("|", "\\|")


def table_lines(header: Iterable[object], rows: Iterable[Iterable[object]]) -> list[str]:
    """Lines of a GFM table (header, ``|---|`` delimiter, one line per row), every cell escaped.
    Raises ValueError when a row's cell count differs from the header's."""
    head = [escape_cell(h) for h in header]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, row in enumerate(rows):
        cells = [escape_cell(c) for c in row]
        if len(cells) != len(head):
            raise ValueError(f"row {i} has {len(cells)} cells, the header {len(head)}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def split_row(line: str) -> list[str]:
    """Cells of one table row as GFM splits them: at unescaped pipes, outer pipes optional."""
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    return [c.strip() for c in _UNESCAPED_PIPE.split(s)]


def _is_delimiter(line: str) -> bool:
    if "-" not in line or ("|" not in line):
        return False
    return all(_DELIMITER_CELL.match(c) for c in split_row(line))


def find_tables(text: str) -> list[MarkdownTable]:
    """Every table of a markdown document: a non-blank line followed by a delimiter row, then
    the rows up to the next blank line. Fenced code blocks are skipped. A header whose cell
    count differs from its delimiter row's is still returned (GFM would not render it)."""
    lines = text.splitlines()
    tables: list[MarkdownTable] = []
    in_fence = False
    i = 0
    while i < len(lines):
        line = lines[i]
        if _FENCE.match(line):
            in_fence = not in_fence
            i += 1
            continue
        if in_fence or i + 1 >= len(lines) or not line.strip() or "|" not in line or not _is_delimiter(lines[i + 1]):
            i += 1
            continue
        header, delim = split_row(line), split_row(lines[i + 1])
        rows = []
        j = i + 2
        while j < len(lines) and lines[j].strip() and not _FENCE.match(lines[j]):
            rows.append(split_row(lines[j]))
            j += 1
        tables.append(MarkdownTable(i + 1, header, len(delim), rows))
        i = j
    return tables


def table_problems(text: str, source: str = "markdown") -> list[str]:
    """One message per malformed table row in ``text`` (``source:line: ...``); empty when every
    table renders with all its cells: header and delimiter row agree, every row has the header's
    cell count."""
    problems = []
    for t in find_tables(text):
        if len(t.header) != t.delimiter_cells:
            problems.append(f"{source}:{t.line}: header has {len(t.header)} cells, the delimiter row "
                            f"{t.delimiter_cells} (the table does not render; escape '|' in cells as '\\|')")
        for k, row in enumerate(t.rows):
            if len(row) != len(t.header):
                problems.append(f"{source}:{t.line + 2 + k}: row has {len(row)} cells, the header {len(t.header)}")
    return problems


GENERATED_BEGIN = "<!-- metrics:begin -->"
GENERATED_END = "<!-- metrics:end -->"


def replace_generated(text: str, block: str) -> str | None:
    """``text`` with what stands between the :data:`GENERATED_BEGIN`/:data:`GENERATED_END` markers
    replaced by ``block`` (a model card's measured table), or None when the markers are missing."""
    if GENERATED_BEGIN not in text or GENERATED_END not in text.split(GENERATED_BEGIN, 1)[1]:
        return None
    head, rest = text.split(GENERATED_BEGIN, 1)
    _, tail = rest.split(GENERATED_END, 1)
    return f"{head}{GENERATED_BEGIN}\n{block.strip()}\n{GENERATED_END}{tail}"


def generated_block(text: str) -> str | None:
    """What stands between the markers (stripped), or None when they are missing."""
    new = replace_generated(text, "")
    return None if new is None else text.split(GENERATED_BEGIN, 1)[1].split(GENERATED_END, 1)[0].strip()
