"""docs/columns.md is the rendering of the catalogues' own column metadata."""

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_column_docs_are_up_to_date():
    spec = importlib.util.spec_from_file_location("make_column_docs", REPO / "docs" / "make_column_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (REPO / "docs" / "columns.md").read_text() == module.render(), "run python docs/make_column_docs.py"
