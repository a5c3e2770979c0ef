"""``--verbose/--quiet``: the level of the standard ``logging`` tree under ``fdtools``.

Library modules log with ``logging.getLogger(__name__)``; the CLI shows WARNING and above by
default, INFO with ``-v``, DEBUG with ``-vv``; ``-q`` shows only errors, hides progress bars and
ignores data warnings (FdtoolsDataWarning).
Results (tables, ``--json``) go to stdout and are never affected.
"""

from __future__ import annotations

import logging

from rich.logging import RichHandler

LEVELS = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO, 2: logging.DEBUG}
_state = {"quiet": False}


def configure(verbose: int = 0, quiet: bool = False) -> int:
    """Set up the ``fdtools`` logger for one command; returns the level chosen."""
    from fdtools.cli._common import err_console

    level = LEVELS[-1 if quiet else min(max(verbose, 0), 2)]
    _state["quiet"] = quiet
    root = logging.getLogger("fdtools")
    for handler in list(root.handlers):
        if getattr(handler, "_fdtools_cli", False):
            root.removeHandler(handler)
    handler = RichHandler(console=err_console, show_time=verbose >= 2, show_path=verbose >= 2, markup=False, rich_tracebacks=False)
    handler._fdtools_cli = True  # type: ignore[attr-defined]
    handler.setFormatter(logging.Formatter("%(message)s" if verbose < 2 else "%(name)s: %(message)s"))
    root.addHandler(handler)
    root.setLevel(level)
    if quiet:
        import warnings

        from fdtools.errors import FdtoolsDataWarning

        warnings.filterwarnings("ignore", category=FdtoolsDataWarning)
    return level


def quiet() -> bool:
    return _state["quiet"]
