"""The type check of the annotated API: mypy (pinned in requirements.txt, configured in
pyproject.toml [tool.mypy]) on nocs/, metrics/, datagen/ and fastposecnn/, whose functions are
annotated (but for the modules it exempts), must find no error."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_nocs_metrics_and_the_command_lines_type_check():
    proc = subprocess.run([sys.executable, "-m", "mypy", "--config-file", "pyproject.toml"],
                          cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]
    assert "Success: no issues found" in proc.stdout
