"""Memory a geometry image needs, estimated from its declared size before anything is allocated.

Sampling an ``n × n`` image and measuring its rebuilt mesh, or reading an ``n × n`` EXR and
rebuilding its mesh, take memory in proportion to ``n²``; :func:`toolkit.budget.check_memory`
turns a size too large for the memory budget into a one-line refusal naming the size and the
estimate.
"""

from __future__ import annotations

from toolkit.budget import check_memory

__all__ = ["image_memory", "check_image_memory", "read_memory", "check_read_memory"]

# Peak bytes per image node of one size tried (sampling, the rebuilt mesh, its BVH and the
# measurement) and per measurement sample, with a margin: the model behind the memory check.
NODE_BYTES = 2400
SAMPLE_BYTES = 640
# Reading an image and rebuilding its mesh: bytes per node, and per node and channel.
READ_NODE_BYTES = 320
READ_CHANNEL_BYTES = 64


def image_memory(size: int, samples: int, equalize_size: int = 0) -> int:
    """Estimated peak bytes of trying one image ``size`` with ``samples`` measurement samples."""
    return NODE_BYTES * max(int(size), int(equalize_size)) ** 2 + SAMPLE_BYTES * int(samples)


def check_image_memory(size: int, samples: int, equalize_size: int = 0) -> None:
    """Refuse an image size whose estimated peak passes the memory budget, before sampling it."""
    check_memory(
        f"geometry image {size}x{size}",
        image_memory(size, samples, equalize_size),
        "choose a smaller size or --max-size, or raise the budget",
    )


def read_memory(width: int, height: int, channels: int) -> int:
    """Estimated peak bytes of reading a ``width × height`` image of ``channels`` and rebuilding its mesh."""
    return int(width) * int(height) * (READ_NODE_BYTES + READ_CHANNEL_BYTES * int(channels))


def check_read_memory(where: str, width: int, height: int, channels: int) -> None:
    """Refuse an image whose declared size passes the memory budget, before its pixels are read."""
    check_memory(
        f"{where}: image {width}x{height} with {channels} channels",
        read_memory(width, height, channels),
        "raise the budget to read it",
    )
