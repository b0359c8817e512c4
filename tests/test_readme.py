"""The README's Python examples run as printed."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_python_examples_run(capsys):
    blocks = _python_blocks()
    assert blocks, "the README has a Python quick start"
    for code in blocks:
        exec(compile(code, str(README), "exec"), {"__name__": "readme"})
    assert capsys.readouterr().out.strip()


def test_readme_speed_table_is_the_stored_run():
    """The README's speed table is ``python benchmarks/throughput.py --table docs/perf.json``."""
    import json
    import sys

    root = README.parent
    sys.path.insert(0, str(root / "benchmarks"))
    try:
        from throughput import speed_table
    finally:
        sys.path.pop(0)
    text = README.read_text()
    start = "<!-- speed table: python benchmarks/throughput.py --table docs/perf.json -->"
    end = "<!-- end -->"
    assert start in text, "the README's speed table has its marker"
    block = text.split(start, 1)[1].split(end, 1)[0]
    assert block.strip() == speed_table(json.loads((root / "docs" / "perf.json").read_text()))
