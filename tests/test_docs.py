"""The README's Python example runs as written (the public API it shows exists and
behaves as described)."""

import re
from pathlib import Path


def test_readme_python_example_runs(capsys, tmp_path, monkeypatch):
    import pytest
    pytest.importorskip("control")
    pytest.importorskip("fmpy")
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 3, "the README has its Python examples"
    monkeypatch.chdir(tmp_path)
    for code in blocks:                 # each block on its own, as a reader would paste it
        exec(compile(code, "README.md", "exec"), {})
    duration, error_mm = (float(v) for v in capsys.readouterr().out.split())
    assert 5.0 < duration < 30.0 and error_mm < 1.0
