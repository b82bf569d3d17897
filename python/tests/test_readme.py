"""Every ```python block of the README runs, from the repository's root
(the paths in them are the examples'), with the tool on the PATH."""

import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT, servoease_bin


def blocks(path):
    text = path.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"^```python\n(.*?)^```", text, re.S | re.M):
        line = text.count("\n", 0, m.start()) + 2
        out.append(pytest.param(m.group(1), id=f"{path.name}:{line}"))
    return out


@pytest.mark.parametrize("code", blocks(ROOT / "README.md") + blocks(ROOT / "python" / "README.md"))
def test_the_readme_block_runs(code, tmp_path):
    # Blocks that are a fragment of a test file get its imports.
    script = tmp_path / "block.py"
    script.write_text("import pytest, subprocess\n" + code)
    env = dict(os.environ)
    env["PATH"] = f"{servoease_bin().parent}{os.pathsep}{env.get('PATH', '')}"
    out = subprocess.run([sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_readme_has_python_blocks():
    assert len(blocks(ROOT / "README.md")) >= 6
