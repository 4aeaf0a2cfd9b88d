"""The README's Python example runs as written (the public API it shows exists and
behaves as described)."""

import re
from pathlib import Path


def test_readme_python_example_runs(capsys):
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has a Python example"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    duration, error_mm = (float(v) for v in capsys.readouterr().out.split())
    assert 5.0 < duration < 30.0 and error_mm < 1.0
