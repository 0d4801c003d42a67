"""Bone map files: humanoid roles named by hand, for rigs whose names nobody can guess.

A TOML file with one table, ``[roles]``: each key a humanoid role (the VRM names of
:data:`armatura.skeleton.bone_map.ROLES`: ``hips``, ``head``, ``leftHand``, ``rightUpperLeg``,
...), each value the name of the avatar's joint that plays it::

    # my_rig.toml
    [roles]
    head = "Head_M"
    leftHand = "Wrist_L"
    rightHand = "Wrist_R"

Roles left out are found as :func:`armatura.skeleton.bone_map.find_bone_map` finds them
(names, then topology, around the roles given). Errors are
:class:`~armatura.errors.ParseError` naming the file and, for a bad value, its pointer
(``my_rig.toml:/roles/head: no joint named 'Head_M' in the avatar``): not UTF-8, malformed
TOML, no ``[roles]`` table, an unknown role, a value that is not a string, a name that is not
a joint of the avatar (when the avatar's ``names`` are given). The file's size and nesting are
held to :mod:`armatura.limits`.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

from armatura.errors import ParseError
from armatura.io.files import decode_text, read_bytes
from armatura.limits import check_document, check_file_size, parse_failure
from armatura.skeleton.bone_map import ROLES

__all__ = ["read_bone_map"]


def read_bone_map(
    path: str | os.PathLike[str], names: Sequence[str] | None = None
) -> dict[str, str]:
    """``{role: joint name}`` from a bone map file (see the module docstring); with the
    avatar's joint ``names``, each name must be one of them."""
    p = Path(path)
    check_file_size(p)
    text = decode_text(read_bytes(p, "a TOML bone map"), p, "a TOML bone map")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(p, f"malformed TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # an integer of 4,300 digits, or too deep
        raise parse_failure(exc, text, p) from None
    check_document(data, p)
    roles = data.get("roles")
    if not isinstance(roles, dict):
        got = "nothing" if roles is None else type(roles).__name__
        raise ParseError(p, f"expected a [roles] table (role = joint name), got {got}")
    known = set(names) if names is not None else None
    out: dict[str, str] = {}
    for role, joint in roles.items():
        pointer = f"/roles/{role}"
        if role not in ROLES:
            raise ParseError(
                p, f"unknown role {role!r}; expected one of {', '.join(ROLES)}", pointer=pointer
            )
        if not isinstance(joint, str):
            raise ParseError(
                p, f"expected a joint name (a string), got {type(joint).__name__}", pointer=pointer
            )
        if known is not None and joint not in known:
            raise ParseError(p, f"no joint named {joint!r} in the avatar", pointer=pointer)
        out[role] = joint
    return out
