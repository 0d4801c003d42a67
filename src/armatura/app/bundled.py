"""The data that ships in the package: the CMU walk and the locomotion ladder.

Credits: ``armatura/data/CREDITS.md``. ``armatura info --example``, ``armatura demo`` and
``armatura machine --example`` read these.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["bundled_motion", "locomotion_machine"]


def _data(name: str) -> Path:
    return Path(str(resources.files("armatura.data").joinpath(name)))


def bundled_motion() -> Path:
    """Path of the CMU walk that ships in the package (subject 131, trial 01, start-walk-stop)."""
    return _data("walk.bvh")


def locomotion_machine() -> Path:
    """Path of the shipped locomotion ladder (idle, walk, run, sprint, crouch), a machine TOML."""
    return _data("locomotion.toml")
