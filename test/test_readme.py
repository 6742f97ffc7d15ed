"""The README's "What is where" table names only paths that exist."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PATHLIKE = re.compile(r"`([^`\s]+(?:/|\.py|\.yaml|\.md|\.urdf|\.toml|\.xml))`")


def table_rows() -> list:
    text = (REPO / "README.md").read_text()
    section = text.split("## What is where", 1)[1].split("\n## ", 1)[0]
    return [line for line in section.splitlines() if line.startswith("| `")]


def named_paths() -> list:
    """(row folder, path) of every path-like name in the table."""
    out = []
    for row in table_rows():
        cells = [c.strip() for c in row.strip("|").split("|")]
        folder = cells[0].strip("`")
        for name in PATHLIKE.findall(row):
            out.append((folder, name))
    return out


def test_the_table_names_paths():
    assert len(table_rows()) >= 8 and len(named_paths()) >= 20


def test_every_path_in_the_table_exists():
    missing = [
        f"{folder} {name}"
        for folder, name in named_paths()
        if not ((REPO / name).exists() or (REPO / folder / name).exists())
    ]
    assert missing == []
