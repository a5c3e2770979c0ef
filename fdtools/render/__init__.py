"""Preview videos of store sequences: offscreen mesh rendering, rig curves, H.264 + audio writing."""

from fdtools.render.preview import render_sequence
from fdtools.render.video import Mp4Writer, RenderError, probe_video

__all__ = ["render_sequence", "Mp4Writer", "RenderError", "probe_video"]
