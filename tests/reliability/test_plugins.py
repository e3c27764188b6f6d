"""A broken third-party plugin is a clear error for its own id and does not take the other filters down."""

from importlib.metadata import EntryPoint

import pytest

from toolkit import registry
from toolkit.app.cli import main
from toolkit.errors import GraphError


@pytest.fixture()
def broken_plugin(monkeypatch):
    eps = dict(registry._discover())
    eps["broken_plugin"] = EntryPoint(name="broken_plugin", value="no_such_package.mod:FILTER", group=registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "_entry_points", eps)


def test_a_broken_plugin_is_named_and_the_rest_still_work(broken_plugin, capsys):
    with pytest.raises(GraphError, match="filter 'broken_plugin' cannot be loaded from no_such_package.mod:FILTER"):
        registry.get("broken_plugin")
    assert main(["filters"]) == 0
    out, err = capsys.readouterr()
    assert "spherical_parameterize" in out and "broken_plugin" not in out
    assert "warning: filter 'broken_plugin' cannot be loaded" in err
