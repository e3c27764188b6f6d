"""Channel names of a geometry image, and their canonical order.

Position → ``P.X P.Y P.Z``, normal → ``N.X N.Y N.Z``, any other attribute ``name`` with c
components → ``name`` (c = 1), ``name.R name.G name.B [name.A]`` for ``color``,
``name.X name.Y name.Z [name.W]`` (c <= 4) or ``name.0 name.1 ...`` otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["channel_names", "split_channels", "canonical_channel_order", "PREFIX"]

# attribute name -> channel prefix (the rest use their own name)
PREFIX = {"position": "P", "normal": "N"}
_ATTR = {v: k for k, v in PREFIX.items()}
_XYZW = ("X", "Y", "Z", "W")
_RGBA = ("R", "G", "B", "A")


def channel_names(name: str, n_components: int) -> list[str]:
    """EXR channel names of a per-vertex attribute ``name`` with ``n_components`` components."""
    prefix = PREFIX.get(name, name)
    if n_components == 1:
        return [prefix]
    if n_components <= 4:
        suffixes = _RGBA if name in ("color", "colour") else _XYZW
        return [f"{prefix}.{s}" for s in suffixes[:n_components]]
    return [f"{prefix}.{k}" for k in range(n_components)]


def _split_name(channel: str) -> tuple[str, str]:
    prefix, _, suffix = channel.rpartition(".")
    return (prefix, suffix) if prefix else (channel, "")


def _suffix_key(suffix: str) -> tuple[int, int | str]:
    for order in (_XYZW, _RGBA):
        if suffix in order:
            return (0, order.index(suffix))
    if suffix.isdigit():
        return (1, int(suffix))
    return (2, suffix)


def canonical_channel_order(channels: Sequence[str]) -> list[str]:
    """Channels ordered ``P``, ``N``, then the other groups in order of appearance, components
    X Y Z W / R G B A / 0 1 2 ... within a group (undoes EXR's sorting by name)."""
    groups: dict[str, list[str]] = {}
    for ch in channels:
        groups.setdefault(_split_name(ch)[0], []).append(ch)
    first = [g for g in ("P", "N") if g in groups]
    rest = [g for g in groups if g not in ("P", "N")]
    out: list[str] = []
    for g in first + rest:
        out += sorted(groups[g], key=lambda c: _suffix_key(_split_name(c)[1]))
    return out


def split_channels(array: NDArray[np.floating], channels: Sequence[str]) -> dict[str, NDArray]:
    """Group image channels into attributes: ``{"position": (n, n, 3), "normal": ..., name: ...}``.

    Parameters
    ----------
    array : (n, n, C) float
    channels : sequence of C str

    Returns
    -------
    dict of str to (n, n, c) arrays
        Keyed by attribute name (``P`` → ``position``, ``N`` → ``normal``), components in
        :func:`canonical_channel_order`.
    """
    array = np.asarray(array)
    channels = list(channels)
    if array.ndim != 3 or array.shape[2] != len(channels):
        raise ValueError(f"`array` has shape {array.shape} but {len(channels)} channel names were given")
    if len(set(channels)) != len(channels):
        raise ValueError(f"duplicate channel names in {channels}")
    index = {c: k for k, c in enumerate(channels)}
    out: dict[str, NDArray] = {}
    for ch in canonical_channel_order(channels):
        prefix = _split_name(ch)[0]
        out.setdefault(_ATTR.get(prefix, prefix), []).append(index[ch])
    return {name: array[:, :, idx] for name, idx in out.items()}
