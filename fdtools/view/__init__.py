"""``fdtools view``: a local web viewer (127.0.0.1) for store datasets and sampled predictions."""

from fdtools.view.server import ViewerData, ViewerServer, start_viewer

__all__ = ["ViewerData", "ViewerServer", "start_viewer"]
