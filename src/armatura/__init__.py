"""armatura: character motion generation for VR and games.

Conventions (quaternions x, y, z, w; +Y up; meters, seconds, radians; ``parents[j] < j``;
batch-first arrays) are written once in docs/conventions.md.
"""

from armatura.errors import (
    ArmaturaError,
    ArmaturaWarning,
    ParseError,
    UnsupportedError,
    ValidationError,
)

__version__ = "0.1.0"

__all__ = [
    "ArmaturaError",
    "ArmaturaWarning",
    "ParseError",
    "UnsupportedError",
    "ValidationError",
    "__version__",
]
