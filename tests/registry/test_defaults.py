"""One default per parameter: a filter's core function defaults to what its declaration says.

The core function is the one named like the filter id in ``filters/<id>.py``; for every
parameter both the declaration and the function's signature name, the signature's
default must equal the declared default (a percentage default as its declared ``Pct``),
so a Python caller of the core, a graph node and the CLI run the same settings.
"""

import importlib
import inspect

import pytest

from toolkit import registry
from toolkit.params import Pct

IDS = registry.ids()


def _core(filter_id):
    return getattr(importlib.import_module(f"filters.{filter_id}"), filter_id, None)


@pytest.mark.parametrize("filter_id", IDS)
def test_core_defaults_are_the_declared_ones(filter_id):
    core = _core(filter_id)
    if core is None:
        pytest.skip(f"filters/{filter_id}.py has no core function {filter_id}()")
    signature = inspect.signature(core).parameters
    declared = {p.name: p.default for p in registry.get(filter_id).params}
    shared = [name for name in declared if name in signature and signature[name].default is not inspect.Parameter.empty]
    differ = {
        name: (signature[name].default, declared[name]) for name in shared if not _same(signature[name].default, declared[name])
    }
    assert differ == {}, f"{filter_id}: core default vs declared default"


def _same(core_default, declared_default):
    if isinstance(declared_default, Pct):
        return isinstance(core_default, Pct) and core_default == declared_default
    if isinstance(declared_default, float) or isinstance(core_default, float):
        return (
            not isinstance(core_default, bool)
            and isinstance(core_default, (int, float))
            and float(core_default) == float(declared_default)
        )
    return type(core_default) is type(declared_default) and core_default == declared_default


def test_the_comparison_sees_a_drifted_default():
    # the check itself: a differing value, a percentage against its number and a bool
    # against an int are all differences
    assert not _same(0.5, 1.0)
    assert not _same(0.5, Pct(0.5))
    assert not _same(1, True)
    assert _same(10, 10.0) and _same(Pct(2.0), Pct(2.0)) and _same("auto", "auto")
