"""The suite reads nothing outside the repository: every asset a test uses is in tests/data."""

from __future__ import annotations

import re
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def test_no_test_reaches_outside_the_repository() -> None:
    # the folder beside the checkout that tests once read, spelled in two halves so that this
    # file does not match its own search
    beside = "sha" + "red"
    outside = re.compile(rf'"{beside}"\s*/|\.\./{beside}|parents\[\d\]\.parent\b')
    bad = [
        f"{path.relative_to(TESTS)}:{n}: {line.strip()}"
        for path in sorted(TESTS.rglob("*.py"))
        if path.name != Path(__file__).name
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if outside.search(line)
    ]
    assert not bad, "\n".join(bad)


def test_credits_cover_every_asset() -> None:
    credits = (TESTS / "data" / "CREDITS.md").read_text()
    assets = [p for p in (TESTS / "data").rglob("*") if p.is_file() and p.suffix != ".md"]
    assert assets
    missing = [p.name for p in assets if p.name not in credits and p.parent.name not in credits]
    assert not missing, f"tests/data/CREDITS.md does not credit {missing}"
