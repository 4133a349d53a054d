"""The reference character: a stylised head with the 52 ARKit morph targets.

``build_head()`` returns GLB bytes generated from this package's code (no third-party
mesh): skin with lips and a mouth slit, eyelids, brows, teeth, tongue, a mouth cavity,
rotatable eyes (nodes ``EyeLeft``/``EyeRight``), a ``Head`` node to rotate and a static
neck.  ``write_head(path)`` writes it.  Pure numpy.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["build_head", "write_head", "HEAD_NODE", "EYE_NODES"]

HEAD_NODE = "Head"
EYE_NODES = ("EyeLeft", "EyeRight")


def build_head() -> bytes:
    from faced.character.build import build_head as _build
    return _build()


def write_head(path: str | Path) -> int:
    """Write the reference head to ``path``; returns the number of bytes written."""
    data = build_head()
    Path(path).write_bytes(data)
    return len(data)
