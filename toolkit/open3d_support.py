"""Lazy, guarded import of Open3D (importing it costs about 2 s).

``EGL_PLATFORM=surfaceless`` is set before the import so that the offscreen renderer of
``open3d-cpu`` 0.19 works headless.
"""

from __future__ import annotations

import os
from functools import lru_cache
from typing import Any

from toolkit.errors import MissingDependencyError

__all__ = ["o3d"]


@lru_cache(maxsize=1)
def o3d() -> Any:
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    try:
        import open3d
    except Exception as exc:  # ImportError, or OSError for a missing shared library
        raise MissingDependencyError(
            f"Open3D is not usable ({type(exc).__name__}: {exc}); pip install 'open3d-cpu==0.19.0'"
        ) from None
    return open3d
