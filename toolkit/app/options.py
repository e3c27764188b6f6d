"""Command-line options generated from filter declarations, so each option has one source of truth.

A command names the filter parameters it exposes; the flag, its help text, its choices and its
default come from the :class:`~toolkit.params.Param` declared by the filter (the way
``pdal --options`` prints a stage's declared options). Values are checked by the same
``Param.check`` a graph node uses, before anything runs.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Mapping
from typing import Any

from toolkit import registry
from toolkit.params import Bool, Choice, parse_cli_value

__all__ = ["add_filter_options", "filter_params", "flag_for", "refuse_unused"]

_DEST = "_filter_option__"


def flag_for(name: str) -> str:
    """The command-line flag of parameter ``name`` (``split_mode`` -> ``--split-mode``)."""
    return "--" + name.replace("_", "-")


def add_filter_options(
    parser: argparse.ArgumentParser | Any,
    filter_id: str,
    names: Iterable[str],
    *,
    flags: Mapping[str, str] | None = None,
    prefix: str = "",
    required: Iterable[str] = (),
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Add one option per declared parameter of ``filter_id`` in ``names`` to ``parser``.

    ``flags`` renames a flag (``{"octahedral_map": "--map"}``); ``prefix`` starts each help text
    (``"adaptive: "``); parameters in ``required`` must be given; ``defaults`` gives a command its
    own default for a parameter (checked like a given value). Other options default to "not given",
    so the filter's own default applies. Booleans become ``--name`` / ``--no-name`` pairs.
    """
    spec = registry.get(filter_id)
    required = set(required)
    for name in names:
        param = spec.param(name)
        flag = (flags or {}).get(name, flag_for(name))
        own = (defaults or {}).get(name)
        default = param.to_written(param.default) if own is None else own
        shown = f'"{default}"' if isinstance(default, str) else default
        text = f"{prefix}{param.doc}" + ("" if name in required else f" (default {shown})")
        text = text.replace("%", "%%")
        dest = f"{_DEST}{filter_id}__{name}"
        extra: dict[str, Any] = {"required": True} if name in required else {"default": own}
        if isinstance(param, Bool):
            parser.add_argument(flag, dest=dest, action=argparse.BooleanOptionalAction, help=text, **extra)
        elif isinstance(param, Choice):
            parser.add_argument(flag, dest=dest, choices=param.choices, help=text, **extra)
        else:
            parser.add_argument(flag, dest=dest, metavar=param.kind.upper(), help=text, **extra)


def filter_params(args: argparse.Namespace, filter_id: str, *, where: str = "") -> dict[str, Any]:
    """The parameters of ``filter_id`` given on the command line, checked against the declaration."""
    spec = registry.get(filter_id)
    given: dict[str, Any] = {}
    head = f"{_DEST}{filter_id}__"
    for key, value in vars(args).items():
        if key.startswith(head) and value is not None:
            name = key[len(head) :]
            given[name] = parse_cli_value(value) if isinstance(value, str) and not isinstance(spec.param(name), Choice) else value
    spec.check_params(dict(given), where or filter_id)
    return given


def refuse_unused(command: str, given: Iterable[str], why: str) -> None:
    """A usage error (exit 2) naming options given that the chosen mode would ignore, instead of ignoring them."""
    import sys

    flags = [flag_for(name) for name in given]
    if flags:
        print(
            f"symsphere {command}: error: {' '.join(flags)} {'applies' if len(flags) == 1 else 'apply'} only {why}",
            file=sys.stderr,
        )
        raise SystemExit(2)
