"""Lazy, guarded import of Open3D.

``EGL_PLATFORM=surfaceless`` is set before the import so that the offscreen renderer of
``open3d-cpu`` 0.19 works headless. Open3D's own ``__init__`` imports its machine-learning
package ``open3d.ml``, which imports scikit-learn and scipy.stats and takes most of the
import time. symsphere uses none of it, so an empty ``open3d.ml`` module is put in place
first (set ``SYMSPHERE_OPEN3D_ML=1`` to import the real one). Likewise its Plotly/Dash web
viewer (``open3d.visualization.draw_plotly``, which imports plotly and dash) is replaced by a
module whose functions say how to get the real one (``SYMSPHERE_OPEN3D_PLOTLY=1``).
"""

from __future__ import annotations

import os
import sys
import types
from functools import lru_cache
from typing import Any

from toolkit.errors import MissingDependencyError, raise_interrupt

__all__ = ["o3d"]


def _plotly_stub() -> types.ModuleType:
    mod = types.ModuleType("open3d.visualization.draw_plotly")

    def unavailable(*args: Any, **kwargs: Any) -> None:
        raise MissingDependencyError(
            "symsphere skips Open3D's Plotly viewer; set SYMSPHERE_OPEN3D_PLOTLY=1 before the first Open3D use to get it"
        )

    mod.draw_plotly = mod.draw_plotly_server = unavailable
    return mod


@lru_cache(maxsize=1)
def o3d() -> Any:
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    if "open3d" not in sys.modules and not os.environ.get("SYMSPHERE_OPEN3D_ML"):
        sys.modules.setdefault("open3d.ml", types.ModuleType("open3d.ml"))
    if "open3d" not in sys.modules and not os.environ.get("SYMSPHERE_OPEN3D_PLOTLY"):
        sys.modules.setdefault("open3d.visualization.draw_plotly", _plotly_stub())
    try:
        import open3d
    except Exception as exc:  # ImportError, or OSError for a missing shared library
        raise_interrupt(exc)
        raise MissingDependencyError(
            f"Open3D is not usable ({type(exc).__name__}: {exc}); pip install 'open3d-cpu==0.19.0'"
        ) from None
    return open3d
