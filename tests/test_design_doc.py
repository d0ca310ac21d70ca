"""docs/DESIGN.md names real places: every `file: name` it cites is defined in that file."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
DESIGN = ROOT / "docs" / "DESIGN.md"
CITED = re.compile(r"`((?:lab|tests)/[\w/]+\.py)(?:: ([\w., ]+))?`")


def _defines(source: str, name: str) -> bool:
    return re.search(rf"^\s*(def|class) {name}\b|^{name}\b.*=", source, re.M) is not None


def test_every_cited_file_and_name_exists() -> None:
    cited = CITED.findall(DESIGN.read_text())
    assert len(cited) > 30
    for path, names in cited:
        file = ROOT / path
        assert file.is_file(), path
        source = file.read_text()
        for name in filter(None, (n.strip() for n in names.split(","))):
            assert _defines(source, name.split(".")[-1]), f"{path}: {name}"
