"""Where the test suite's real assets live: ``tests/data`` (credits and licences in
``tests/data/CREDITS.md``). Tests read nothing outside the repository."""

from pathlib import Path

TEST_DATA = Path(__file__).resolve().parent / "data"
