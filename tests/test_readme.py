"""The README's Python examples run as written (a newcomer's first contact)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_python_examples():
    assert len(BLOCKS) >= 2


#: blocks that start worker processes (seconds each on 2 cores) run in the slow suite only
SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    "k", [pytest.param(k, marks=SLOW) if "workers=" in block else k for k, block in enumerate(BLOCKS)]
)
def test_readme_example_runs(k, tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)  # examples may write files
    exec(compile(BLOCKS[k], f"README block {k}", "exec"), {"__name__": "__readme__"})
