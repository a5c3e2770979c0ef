"""Reading input that may be hostile, within bounds: JSON/YAML documents (size, depth, alias expansion,
integer size), archives (zipped stores, tar headers) and the files a file names (glTF buffers, USD
sublayers, store symlinks), which must stay in its folder.

Every reader, the store and the exporters go through these; they import nothing of fdtools but its
errors, so any layer may use them.
"""
