"""The docs' measured tables are what their result files say (tools/docs_tables.py renders them)."""

import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_marked_table_is_rendered_from_its_results():
    tool = runpy.run_path(str(ROOT / "tools" / "docs_tables.py"))
    marked = 0
    for path in tool["docs"]():
        text = path.read_text()
        marked += text.count("<!-- table: ")
        assert tool["render"](text) == text, f"{path.name}: run python tools/docs_tables.py"
    assert marked >= 2
