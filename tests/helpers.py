"""Helpers shared by the tests that run the `pnlk` command line."""

from __future__ import annotations

import subprocess
import sys


def pnlk(*args, check=True) -> subprocess.CompletedProcess:
    """Run `python -m pnlk ARGS`; with ``check``, fail with its stderr unless it exits 0."""
    r = subprocess.run([sys.executable, "-m", "pnlk", *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"pnlk {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


def assert_clean_error(r: subprocess.CompletedProcess, pattern: str) -> None:
    """Exit code 2 and one `pnlk: error: ...` line that contains ``pattern``, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("pnlk: error: ") and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert pattern in r.stderr, r.stderr
