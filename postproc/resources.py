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


def parser_cache(name: str) -> str | bool:
    """Where lark keeps the built LALR tables of grammar ``name`` (lark's ``cache`` option):
    a file in this user's own cache folder (``$XDG_CACHE_HOME/postproc`` or ``~/.cache/postproc``,
    mode 0700). Building the KRL parser takes 0.3 to 0.8 s, loading it about 30 ms. Lark checks
    the grammar's hash in the file and rebuilds a stale one. False (no cache) where that folder
    cannot be made ours, or with ``POSTPROC_NO_PARSER_CACHE`` set: a cache in a shared folder
    such as /tmp could be planted by another user (lark unpickles it)."""
    import os

    if os.environ.get("POSTPROC_NO_PARSER_CACHE"):
        return False
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(base) / "postproc"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = folder.stat()
        if hasattr(os, "getuid") and (st.st_uid != os.getuid() or st.st_mode & 0o022):
            return False
        if not os.access(folder, os.W_OK):
            return False
    except OSError:
        return False
    return str(folder / f"{name}.lark-tables")


def lalr_parser(name: str, propagate_positions: bool):
    """The lark LALR parser (contextual lexer) of ``grammars/<name>.lark``, its tables kept in
    :func:`parser_cache`."""
    from lark import Lark

    return Lark(
        grammar_path(name).read_text(encoding="utf-8"),
        parser="lalr",
        lexer="contextual",
        propagate_positions=propagate_positions,
        maybe_placeholders=False,
        cache=parser_cache(name),
    )
