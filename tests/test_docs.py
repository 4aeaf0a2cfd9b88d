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
        if "import fmpy" in code:
            _in_own_process(code, tmp_path)
        else:
            exec(compile(code, "README.md", "exec"), {})
    duration, error_mm = (float(v) for v in capsys.readouterr().out.split())
    assert 5.0 < duration < 30.0 and error_mm < 1.0


def _in_own_process(code, cwd):
    """The FMPy block in a process of its own, as the README advises: pythonfmu's runtime
    freed inside a Python host may abort it as it exits, after its results (upstream
    NTNU-IHB/PythonFMU#228). The block must run to its end; an abort after it is that."""
    import signal
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-c", code + "\nprint('__block_done__', flush=True)\n"], cwd=cwd,
                       capture_output=True, text=True, timeout=600)
    assert "__block_done__" in p.stdout, f"the README's FMPy block failed (exit {p.returncode}): {p.stderr[-2000:]}"
    assert p.returncode in (0, -signal.SIGABRT), p.stderr[-2000:]
