"""Pictures only: stick-figure, mesh, face and crowd previews (GIF/MP4), PNG plots of
animation curves, and the encoders that write them. No job lives here (see :mod:`armatura.app`).

- :mod:`armatura.render.camera`: :class:`Camera`, :func:`fit_camera` (pure numpy).
- :mod:`armatura.render.preview`: :func:`render_frames`, :func:`write_preview` (stick figures).
- :mod:`armatura.render.curves`: :func:`plot_channels`, :func:`channel_series` (curve plots);
  :mod:`armatura.render.joint_curves`: :func:`plot_bvh_joint` (one joint of a BVH file).
- :mod:`armatura.render.encode`: GIF/MP4/PNG files (imageio, Pillow), written atomically.
- :mod:`armatura.render._mpl`: the one module that imports matplotlib.

Names are loaded on first use, so importing ``armatura.render`` (or a sibling such as
``armatura.render.viewer``) does not import matplotlib.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from armatura.render.camera import Camera, fit_camera
    from armatura.render.curves import Series, channel_series, plot_channels
    from armatura.render.joint_curves import plot_bvh_joint
    from armatura.render.preview import render_frames, write_preview

_HOMES = {
    "Camera": "camera",
    "fit_camera": "camera",
    "Series": "curves",
    "channel_series": "curves",
    "plot_bvh_joint": "joint_curves",
    "plot_channels": "curves",
    "render_frames": "preview",
    "write_preview": "preview",
}
__all__ = [
    "Camera",
    "Series",
    "channel_series",
    "fit_camera",
    "plot_bvh_joint",
    "plot_channels",
    "render_frames",
    "write_preview",
]


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        return getattr(importlib.import_module(f"armatura.render.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
