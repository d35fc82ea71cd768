"""``netsim.__version__``: the installed distribution's version, else the source tree's."""

from __future__ import annotations

import re
from pathlib import Path


def _version() -> str:
    """The version in the installed metadata; in a source tree without one, pyproject's."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("netsim")
    except PackageNotFoundError:
        pass
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    try:
        text = pyproject.read_text(encoding="utf-8")
    except OSError:
        return "unknown"
    # the [project] table's version key (tomllib is 3.11+; netsim supports 3.10)
    project = ("\n" + text).partition("\n[project]")[2].split("\n[", 1)[0]
    match = re.search(r'^version\s*=\s*"([^"]+)"', project, re.MULTILINE)
    return match.group(1) if match else "unknown"


__version__ = _version()
