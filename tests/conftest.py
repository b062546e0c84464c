"""Fixtures that tests in several folders use."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from maglev_env.fileio import check_writable


@pytest.fixture
def readonly_dir(tmp_path: Path) -> Iterator[Path]:
    """A folder in which no file can be created, also for root (immutable attribute)."""
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    immutable = False
    try:
        try:
            check_writable(folder)
        except PermissionError:
            pass
        else:  # root ignores the mode bits
            chattr = shutil.which("chattr")
            if chattr is None or subprocess.run([chattr, "+i", str(folder)]).returncode != 0:
                pytest.skip("cannot make a folder read-only here")
            immutable = True
        yield folder
    finally:
        if immutable:
            subprocess.run([str(shutil.which("chattr")), "-i", str(folder)], check=True)
        folder.chmod(0o755)
