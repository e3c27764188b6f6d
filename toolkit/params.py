"""Typed filter parameters: ``Int, Float, Bool, Choice, Length, Angle, Path, Seed``.

Each parameter declares a default, bounds and a doc. A value goes through two steps:

* :meth:`Param.check` validates a value *as written* (in TOML or Python) and returns
  its canonical written form (``"0.5%"`` stays a percentage; graph files keep it).
* :meth:`Param.resolve` turns the written form into what the filter core receives:
  a ``Length`` written as a percentage becomes mesh units using the reference measure
  (the bounding-box diagonal of the first input), an ``Angle`` stays in degrees
  (wrappers convert to radians once), a ``Path`` is made absolute against the graph
  file's folder.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from toolkit.errors import ParamError

__all__ = [
    "Pct",
    "Param",
    "Int",
    "Float",
    "Bool",
    "Choice",
    "Length",
    "Angle",
    "Path",
    "Seed",
    "Resolved",
    "parse_cli_value",
]


@dataclass(frozen=True)
class Pct:
    """A length written as a percentage (0-100) of a reference measure."""

    value: float

    def __post_init__(self) -> None:
        if not isinstance(self.value, (int, float)) or isinstance(self.value, bool) or not math.isfinite(self.value):
            raise ParamError(f"a percentage must be a finite number, got {self.value!r}")

    def __str__(self) -> str:
        return f"{self.value:g}%"

    def of(self, reference: float) -> float:
        return self.value / 100.0 * reference

    @staticmethod
    def parse(text: str) -> Pct | None:
        t = text.strip()
        if not t.endswith("%"):
            return None
        try:
            return Pct(float(t[:-1]))
        except ValueError:
            return None


def _num(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Param:
    """Base class; subclasses set ``kind`` and implement :meth:`_check`."""

    name: str
    default: Any = None
    doc: str = ""
    min: Any = None
    max: Any = None
    rule: Callable[[Any], bool] | None = None
    rule_doc: str = ""
    kind = "param"
    unit = ""

    def where(self, where: str) -> str:
        return f"{where}: " if where else ""

    def fail(self, where: str, value: Any, rule: str) -> ParamError:
        shown = f'"{value}"' if isinstance(value, (str, Pct)) else repr(value)
        return ParamError(f"{self.where(where)}{self.name} = {shown}: {rule}")

    def check(self, value: Any, where: str = "") -> Any:
        """Validate a written value; return its canonical written form."""
        value = self._check(value, where)
        if self.rule is not None and not self.rule(value):
            raise self.fail(where, value, f"must be {self.rule_doc}")
        return value

    def _check(self, value: Any, where: str) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def _bounds(self, value: float, where: str, shown: Any = None) -> None:
        shown = value if shown is None else shown
        if self.min is not None and value < self.min:
            raise self.fail(where, shown, f"must be >= {self.min}")
        if self.max is not None and value > self.max:
            raise self.fail(where, shown, f"must be <= {self.max}")

    def resolve(self, written: Any, context: dict[str, Any]) -> Any:
        """Turn a checked written value into the value the filter core receives."""
        return written

    def to_written(self, value: Any) -> Any:
        """The TOML-storable form of a checked value."""
        return value

    def describe(self) -> dict[str, str]:
        rng = ""
        if self.min is not None or self.max is not None:
            lo = "-inf" if self.min is None else str(self.min)
            hi = "inf" if self.max is None else str(self.max)
            rng = f"[{lo}, {hi}]"
        if self.rule_doc:
            rng = f"{rng}, {self.rule_doc}" if rng else self.rule_doc
        default = self.to_written(self.default)
        return {
            "name": self.name,
            "type": self.kind,
            "default": repr(default) if isinstance(default, str) else str(default),
            "unit": self.unit,
            "range": rng,
            "doc": self.doc,
        }


@dataclass(frozen=True)
class Int(Param):
    kind = "int"

    def _check(self, value: Any, where: str) -> int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.fail(where, value, "must be an integer")
        self._bounds(value, where)
        return int(value)


@dataclass(frozen=True)
class Seed(Int):
    kind = "seed"
    min: Any = 0


@dataclass(frozen=True)
class Float(Param):
    kind = "float"

    def _check(self, value: Any, where: str) -> float:
        if not _num(value) or not math.isfinite(value):
            raise self.fail(where, value, "must be a finite number")
        self._bounds(float(value), where)
        return float(value)


@dataclass(frozen=True)
class Angle(Float):
    """An angle in degrees (at every interface)."""

    kind = "angle"
    unit = "degrees"


@dataclass(frozen=True)
class Bool(Param):
    kind = "bool"

    def _check(self, value: Any, where: str) -> bool:
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        if not isinstance(value, bool):
            raise self.fail(where, value, "must be true or false")
        return value


@dataclass(frozen=True)
class Choice(Param):
    choices: tuple[str, ...] = field(default=())
    kind = "choice"

    def _check(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or value not in self.choices:
            from toolkit.errors import did_you_mean

            hint = did_you_mean(str(value), self.choices)
            raise self.fail(where, value, f"must be one of {', '.join(self.choices)}{hint}")
        return value

    def describe(self) -> dict[str, str]:
        d = super().describe()
        d["range"] = "{" + ", ".join(self.choices) + "}"
        return d


@dataclass(frozen=True)
class Path(Param):
    """A file path; relative paths are resolved against the graph file's folder.

    With ``allow_empty``, ``""`` means "no file" and resolves to ``""``. ``extensions`` (lower
    case, with the dot) are the only file types accepted, checked with the other parameters,
    before anything runs.
    """

    kind = "path"
    must_exist: bool = False
    allow_empty: bool = False
    extensions: tuple[str, ...] = ()

    def _check(self, value: Any, where: str) -> str:
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if value == "" and self.allow_empty:
            return ""
        if not isinstance(value, str) or not value:
            raise self.fail(where, value, "must be a non-empty path string")
        if self.extensions and os.path.splitext(value)[1].lower() not in self.extensions:
            raise self.fail(where, value, f"must end in {', '.join(self.extensions)}")
        return value

    def describe(self) -> dict[str, str]:
        d = super().describe()
        if self.extensions:
            d["range"] = ", ".join(self.extensions)
        return d

    def resolve(self, written: Any, context: dict[str, Any]) -> str:
        if written == "" and self.allow_empty:
            return ""
        base = context.get("base_dir") or os.getcwd()
        path = written if os.path.isabs(written) else os.path.join(base, written)
        path = os.path.normpath(path)
        if self.must_exist and not os.path.exists(path):
            raise ParamError(f'{context.get("where", "")}: {self.name} = "{written}": file not found ({path})')
        return path


@dataclass(frozen=True)
class Length(Param):
    """A length: a float in mesh units, or a percentage of ``relative_to`` (``"0.5%"``, ``Pct(0.5)``).

    ``min`` / ``max`` may be floats (mesh units) or :class:`Pct`; a ``Pct`` bound is
    compared with percentages as written and with absolute values once resolved.
    """

    relative_to: str = "bbox_diagonal"
    kind = "length"
    unit = "mesh units or % of bbox diagonal"

    def _check(self, value: Any, where: str) -> float | Pct:
        if isinstance(value, str):
            pct = Pct.parse(value)
            if pct is None:
                raise self.fail(where, value, 'must be a number (mesh units) or a percentage like "0.5%"')
            value = pct
        if isinstance(value, Pct):
            for bound, op, word in ((self.min, lambda a, b: a < b, ">="), (self.max, lambda a, b: a > b, "<=")):
                if isinstance(bound, Pct) and op(value.value, bound.value):
                    raise self.fail(where, value, f"must be {word} {bound} of the {self.relative_to.replace('_', ' ')}")
                if _num(bound) and bound == 0 and op(value.value, 0):
                    raise self.fail(where, value, f"must be {word} 0")
            return value
        if not _num(value) or not math.isfinite(value):
            raise self.fail(where, value, 'must be a number (mesh units) or a percentage like "0.5%"')
        for bound, op, word in ((self.min, lambda a, b: a < b, ">="), (self.max, lambda a, b: a > b, "<=")):
            if _num(bound) and op(value, bound):
                raise self.fail(where, value, f"must be {word} {bound}")
        return float(value)

    def resolve(self, written: Any, context: dict[str, Any]) -> float:
        if not isinstance(written, Pct):
            ref = context.get(self.relative_to)
            if ref is not None and isinstance(self.max, Pct) and written > self.max.of(ref):
                raise ParamError(
                    f"{context.get('where', '')}: {self.name} = {written!r}: must be <= {self.max} of the "
                    f"{self.relative_to.replace('_', ' ')} ({self.relative_to} = {ref:.6g} units)"
                )
            return float(written)
        ref = context.get(self.relative_to)
        if ref is None:
            raise ParamError(
                f'{context.get("where", "")}: {self.name} = "{written}": a percentage needs an input mesh '
                f"to measure its {self.relative_to}"
            )
        return written.of(float(ref))

    def to_written(self, value: Any) -> Any:
        return str(value) if isinstance(value, Pct) else value


class Resolved:
    """Resolved parameter values with attribute access (``p.tolerance``).

    ``written`` keeps the values as written, ``values`` the resolved ones.
    """

    def __init__(self, values: dict[str, Any], written: dict[str, Any]):
        self.values = dict(values)
        self.written = dict(written)

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["values"][name]
        except KeyError:
            raise AttributeError(f"no parameter '{name}'") from None

    def kwargs(self, *exclude: str) -> dict[str, Any]:
        """The resolved values as keyword arguments of a filter's core function, less ``exclude``
        (the parameters its wrapper handles itself): a parameter is then spelled once, in its declaration."""
        return {name: value for name, value in self.values.items() if name not in exclude}

    def __repr__(self) -> str:
        return f"Resolved({self.values})"


def parse_cli_value(text: str) -> Any:
    """Parse a ``--set node.param=VALUE`` string: TOML scalar syntax, else a bare string."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
