"""Fixtures for the io tests: the real BVH files and small files written into tmp_path."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from assets import TEST_DATA

DATA = TEST_DATA / "bvh"
REAL_FILES = sorted(DATA.glob("*.bvh"))


@pytest.fixture(params=REAL_FILES, ids=[p.name for p in REAL_FILES])
def real_file(request: pytest.FixtureRequest) -> Path:
    """Each real BVH file in tests/data/bvh."""
    path: Path = request.param
    return path


@pytest.fixture
def make_bvh(tmp_path: Path) -> Callable[..., Path]:
    """``make_bvh(text, name="walk.bvh")`` writes ``text`` (str or bytes) into tmp_path."""

    def make(text: str | bytes, name: str = "walk.bvh") -> Path:
        path = tmp_path / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, newline="")
        return path

    return make


@pytest.fixture
def small_text() -> str:
    """A valid two-joint file with an End Site and two frames."""
    return SMALL


SMALL = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 10 20 30 40 50 60
4 5 6 15 25 35 45 55 65
"""
