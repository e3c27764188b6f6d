"""docs/architecture.md lists every module of the packages, and no module that is gone."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("toolkit", "filters", "remesh", "geometryimage", "symsphere")
DOC = REPO / "docs" / "architecture.md"


def modules():
    return sorted(
        str(p.relative_to(REPO)) for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py") if "__pycache__" not in p.parts
    )


MODULE = re.compile(r"`((?:" + "|".join(PACKAGES) + r")/[\w/]+\.py)`")


def listed(text):
    return set(MODULE.findall(text))


def test_every_module_is_listed():
    names = listed(DOC.read_text(encoding="utf-8"))
    missing = [m for m in modules() if m not in names]
    assert missing == [], f"docs/architecture.md does not list: {', '.join(missing)}"


def test_every_listed_module_exists():
    gone = sorted(listed(DOC.read_text(encoding="utf-8")) - set(modules()))
    assert gone == [], f"docs/architecture.md lists modules that do not exist: {', '.join(gone)}"


def test_the_check_sees_a_missing_module():
    text = DOC.read_text(encoding="utf-8")
    module = "toolkit/graph.py"
    assert module in listed(text)
    assert module not in listed(text.replace(f"`{module}`", "the graph module"))
