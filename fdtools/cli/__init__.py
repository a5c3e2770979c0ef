"""The ``fdtools`` command line: one Typer app, one module per command group.

Every module in this package that defines ``register(app)`` adds its commands to the app, so a new
command group is one new file and no edit here.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import typer

from fdtools._version import __version__
from fdtools.cli._checks import check_all_options
from fdtools.errors import FdtoolsError

app = typer.Typer(
    name="fdtools",
    help="Speech-driven 3D facial animation: ingest datasets into one zarr store, split, train, sample.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"fdtools {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version_callback, is_eager=True, help="Print the version and exit."),
    verbose: int = typer.Option(0, "--verbose", "-v", count=True, help="More log messages (-v: progress notes, -vv: debug)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only errors: no warnings, notes or progress bars."),
) -> None:
    """fdtools command line."""
    from fdtools.cli._logging import configure

    configure(verbose=verbose, quiet=quiet)


def _register_all() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


_register_all()
check_all_options(app)


def describe_os_error(err: OSError) -> str:
    """``PATH: permission denied`` rather than ``PermissionError: [Errno 13] Permission denied: 'PATH'``."""
    reasons = {FileExistsError: "already exists", PermissionError: "permission denied", NotADirectoryError: "a file where a folder is needed",
               IsADirectoryError: "a folder where a file is needed", FileNotFoundError: "no such file or folder"}
    reason = next((text for kind, text in reasons.items() if isinstance(err, kind)), err.strerror or str(err))
    where = err.filename if err.filename is not None else "?"
    return f"{where}: {reason}" + (f" (-> {err.filename2})" if err.filename2 else "")


def main() -> None:
    """Console entry point: run the app, turning fdtools errors into a one-line message and exit 1."""
    try:
        code = app(standalone_mode=False)
    except FdtoolsError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(1)
    except typer.Exit as ex:
        sys.exit(ex.exit_code)
    except OSError as err:
        typer.echo(f"error: {describe_os_error(err)}", err=True)
        sys.exit(1)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("aborted", err=True)
        sys.exit(130)
    except Exception as err:
        if hasattr(err, "show") and hasattr(err, "exit_code"):  # click usage errors (typer vendors click)
            err.show()
            sys.exit(err.exit_code)
        typer.echo(f"error: {type(err).__name__}: {err}", err=True)
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)
