"""The package README's example runs as written and prints what it says."""

import contextlib
import io
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs():
    text = README.read_text()
    start = text.index("```python\n") + len("```python\n")
    code = text[start : text.index("```", start)]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0] == "320 [160  80  80]", lines
    t, mean_abs_g, energy = lines[1].split(" ", 2)
    assert abs(float(t) - 0.1) < 1e-12 and float(mean_abs_g) > 0 and energy.startswith("(")
