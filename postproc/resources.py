"""Package data: grammars and robot files.

Installed wheels carry ``grammars/`` and ``robots/`` inside the package
(``postproc/grammars``, ``postproc/robots``); a source checkout keeps them at
the repository's top level. Both layouts are found here, so nothing depends on
the working directory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def _data_dir(name: str) -> Path:
    packaged = resources.files("postproc") / name
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parent.parent / name
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(f"postproc data folder {name!r} is missing from the installation")


def grammar_path(name: str) -> Path:
    """Path of ``grammars/<name>.lark``."""
    return _data_dir("grammars") / f"{name}.lark"


def robots_dir() -> Path:
    """Folder holding the bundled ``<id>.toml`` robot files."""
    return _data_dir("robots")
