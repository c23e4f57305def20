"""The README's Python example runs as written, from the repository root."""

import os
import re

from conftest import ROOT


def test_the_readme_python_example_runs(capsys):
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) == 1, "README.md has one Python example"
    assert len(blocks[0].splitlines()) <= 20
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(blocks[0], "README.md", "exec"), {})
    finally:
        os.chdir(here)
    assert "alarm at 15." in capsys.readouterr().out
