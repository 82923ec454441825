"""This package passes flake8 with ament_flake8's line length (99 columns) and the workspace's
ignores (W503, E203), as ``colcon test --packages-select sma_control`` runs it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]


def test_flake8() -> None:
    result = subprocess.run(
        [sys.executable, '-m', 'flake8', '--isolated', '--max-line-length=99',
         '--extend-ignore=W503,E203', '--exclude=build,install,log,__pycache__', str(PACKAGE)],
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f'flake8 found problems:\n{result.stdout}{result.stderr}'
