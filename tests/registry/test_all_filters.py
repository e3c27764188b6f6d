"""Every registered filter: created by id, documented, declared as an entry point, tested, example valid."""

from pathlib import Path

import pytest

from toolkit import registry
from toolkit.docs import stale
from toolkit.graph import Graph

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[2]
IDS = registry.ids()


@pytest.mark.parametrize("filter_id", IDS)
def test_filter_is_well_declared(filter_id):
    spec = registry.get(filter_id)
    assert spec.id == filter_id
    spec.validate_declaration()
    assert all(p.doc for p in spec.params)
    assert spec.summary.endswith(".")


@pytest.mark.parametrize("filter_id", IDS)
def test_filter_has_a_test_file(filter_id):
    assert (REPO / "tests" / "filters" / f"test_{filter_id}.py").exists()


@pytest.mark.parametrize("filter_id", IDS)
def test_filter_is_an_entry_point(filter_id):
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    eps = pyproject["project"]["entry-points"]["symsphere.filters"]
    assert eps.get(filter_id) == f"filters.{filter_id}:FILTER"


@pytest.mark.parametrize("filter_id", IDS)
def test_example_is_a_valid_node(filter_id):
    spec = registry.get(filter_id)
    assert spec.example, "every filter documents an example node"
    g = Graph.loads("schema = 1\n" + spec.example)
    assert any(n.type == filter_id for n in g.nodes.values())
    node = next(n for n in g.nodes.values() if n.type == filter_id)
    spec.check_params(node.params, filter_id)


def test_generated_docs_are_up_to_date():
    assert stale(str(REPO / "docs" / "filters")) == [], "run: symsphere docs build"


def test_meshlab_filters_are_nodes():
    names = registry.ids(include_meshlab=True)
    ml = [n for n in names if n.startswith("meshlab.")]
    assert len(ml) > 200
    spec = registry.get("meshlab.meshing_close_holes")
    assert "maxholesize" in spec.param_names
    assert spec.param("refineholeedgelen").kind == "length"
