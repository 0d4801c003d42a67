"""Previews of motion: stick-figure GIF/MP4 (:mod:`armatura.render.preview`, matplotlib).

Names are loaded on first use, so importing ``armatura.render`` (or a sibling such as
``armatura.render.viewer``) does not import matplotlib.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from armatura.render.preview import Camera, fit_camera, render_frames, write_preview

__all__ = ["Camera", "fit_camera", "render_frames", "write_preview"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("armatura.render.preview"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
