import math

import pytest

from toolkit.errors import ParamError
from toolkit.params import Angle, Bool, Choice, Float, Int, Length, Path, Pct, parse_cli_value


def test_length_written_forms_and_resolution():
    p = Length("tolerance", default=Pct(0.01), min=0, max=Pct(10), doc="d")
    assert p.check("0.5%") == Pct(0.5)
    assert p.check(Pct(2)) == Pct(2)
    assert p.check(0.25) == 0.25
    assert p.resolve(Pct(0.5), {"bbox_diagonal": 4.0}) == pytest.approx(0.02)
    assert p.resolve(0.25, {"bbox_diagonal": 4.0}) == 0.25
    assert p.to_written(Pct(0.5)) == "0.5%"


def test_length_bounds_and_errors_name_the_parameter():
    p = Length("tolerance", default=Pct(0.01), min=0, max=Pct(10), doc="d")
    with pytest.raises(ParamError, match=r"tolerance = \"15%\": must be <= 10%"):
        p.check("15%", "g.toml: node 'n' (x)")
    with pytest.raises(ParamError, match="must be >= 0"):
        p.check(-1.0)
    with pytest.raises(ParamError, match="percentage like"):
        p.check("abc")
    with pytest.raises(ParamError, match="bbox_diagonal = 2"):
        p.resolve(0.5, {"bbox_diagonal": 2.0, "where": "n"})  # 0.5 > 10% of 2
    with pytest.raises(ParamError, match="needs an input mesh"):
        p.resolve(Pct(1), {})


def test_scalar_types():
    assert Int("n", default=1, min=0, max=5, doc="d").check(3.0) == 3
    with pytest.raises(ParamError, match="integer"):
        Int("n", default=1, doc="d").check(2.5)
    with pytest.raises(ParamError, match="<= 5"):
        Int("n", default=1, max=5, doc="d").check(6)
    with pytest.raises(ParamError, match="integer"):
        Int("n", default=1, doc="d").check(True)
    with pytest.raises(ParamError, match="finite"):
        Float("x", default=1.0, doc="d").check(math.nan)
    assert Bool("b", default=False, doc="d").check("true") is True
    with pytest.raises(ParamError):
        Bool("b", default=False, doc="d").check(1)
    assert Angle("a", default=30.0, doc="d").unit == "degrees"


def test_choice_suggests_closest():
    c = Choice("mode", default="auto", choices=("plane", "voronoi", "auto"), doc="d")
    assert c.check("plane") == "plane"
    with pytest.raises(ParamError, match="did you mean 'voronoi'"):
        c.check("voronio")


def test_path_resolves_against_base_dir(tmp_path):
    p = Path("path", default="x.ply", doc="d")
    assert p.resolve("a/b.ply", {"base_dir": str(tmp_path)}) == str(tmp_path / "a" / "b.ply")
    must = Path("path", default="x.ply", must_exist=True, doc="d")
    with pytest.raises(ParamError, match="file not found"):
        must.resolve("nope.ply", {"base_dir": str(tmp_path)})


def test_cli_values_parse_as_toml_scalars():
    assert parse_cli_value("3") == 3
    assert parse_cli_value("0.5") == 0.5
    assert parse_cli_value("true") is True
    assert parse_cli_value('"0.5%"') == "0.5%"
    assert parse_cli_value("0.5%") == "0.5%"
    assert parse_cli_value("voronoi") == "voronoi"


def test_optional_path():
    p = Path("path", default="", allow_empty=True, doc="d")
    assert p.check("") == "" and p.resolve("", {"base_dir": "/x"}) == ""
    with pytest.raises(ParamError, match="non-empty"):
        Path("path", default="a", doc="d").check("")


def test_resolved_values_become_the_core_functions_keywords():
    # every filter wrapper passes its declared parameters through kwargs(): resolved values (a
    # percentage already in mesh units), less the ones the wrapper handles itself
    from toolkit.filterspec import FilterSpec

    spec = FilterSpec(
        id="kw_probe",
        version=1,
        category="test",
        summary="probe",
        params=(
            Length("step", default=Pct(10), relative_to="bbox_diagonal"),
            Int("rounds", default=3),
            Bool("force", default=False),
        ),
    )
    p = spec.resolve_params(spec.check_params({"rounds": 5}, "probe"), {"bbox_diagonal": 2.0, "where": "probe"})
    assert p.kwargs() == {"step": pytest.approx(0.2), "rounds": 5, "force": False}
    assert p.kwargs("force") == {"step": pytest.approx(0.2), "rounds": 5}
