"""``fdtools view STORE [--compare STORE2 ...] [--port N]``: a local web viewer on 127.0.0.1."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from fdtools.cli._common import fail, out_console


def view(
    store: Path = typer.Argument(..., help="Store directory (or packed .zip)."),
    compare: List[Path] = typer.Option([], "--compare", "-c", help="Another store (e.g. sampled predictions) whose sequences can play beside STORE's. Repeatable."),
    port: int = typer.Option(8765, "--port", "-p", min=0, max=65535, help="Port on 127.0.0.1 (0 picks a free one)."),
    verbose: bool = typer.Option(False, "--verbose", help="Log every request."),
    basis: Optional[Path] = typer.Option(None, "--basis", "-b", help="Rig data: blendshape head to pose ARKit-named channels on (default: $FDTOOLS_BASIS, else the ICT head of the shared data when present)."),
    head: bool = typer.Option(True, "--head/--no-head", help="Rig data: pose a blendshape head beside the curves (--no-head: the schematic face)."),
) -> None:
    """Browse datasets, splits and sequences in the browser: meshes or rig curves, with audio, scrubbing and predictions side by side."""
    from fdtools.view.server import ViewerData, ViewerServer

    data = ViewerData([store, *compare], basis=basis, head=head)
    try:
        server = ViewerServer(data, port, verbose=verbose)
    except OSError as err:
        fail(f"cannot listen on 127.0.0.1:{port} ({err.strerror or err}); pick another --port")
    out_console.print(f"fdtools view: {server.url}  (Ctrl-C to stop)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def register(app: typer.Typer) -> None:
    app.command()(view)
