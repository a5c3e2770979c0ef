"""Scripts that run inside other tools (not imported by fdtools itself): ``blender_import`` for Blender."""
