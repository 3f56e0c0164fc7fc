"""Packaged data: engine map, drive cycles, nitrogen reference states, vehicle parameter sets.

See PROVENANCE.md in this folder for where every file comes from.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(*parts: str) -> Path:
    """Absolute path of a packaged data file, e.g. ``data_path("engine", "x.csv")``."""
    return Path(str(resources.files("hhv_nlp.data").joinpath(*parts)))
