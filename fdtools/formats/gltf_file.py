"""Read a glTF (``.gltf`` + its buffers) or GLB file without trusting what it claims.

pygltflib reads whatever a file says: a GLB whose header claims a 2 GB JSON chunk, a ``buffers[].uri``
of ``/etc/passwd`` (then embedded in every GLB exported from the model). Here the GLB chunk lengths
are checked against the file's real size and :data:`~fdtools.untrusted.documents.MAX_DOCUMENT_BYTES`
before anything is read, the JSON goes through :func:`fdtools.untrusted.documents.parse_json`, and every
``buffers[].uri`` and ``images[].uri`` must be a ``data:`` URI of bounded size or a file inside the
model's folder (:func:`fdtools.untrusted.references.resolve_inside`).
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from fdtools.errors import FormatError, MissingDependencyError
from fdtools.untrusted.documents import MAX_DOCUMENT_BYTES, parse_json
from fdtools.untrusted.references import MAX_DATA_URI_BYTES, decode_data_uri, resolve_inside

GLB_MAGIC = b"glTF"
GLTF_ARRAYS = ("accessors", "animations", "buffers", "bufferViews", "cameras", "images", "materials", "meshes", "nodes",
               "samplers", "scenes", "skins", "textures")
JSON_CHUNK, BIN_CHUNK = 0x4E4F534A, 0x004E4942


def pygltflib_module():
    """pygltflib, imported when glTF is first read or written (the optional ``export`` extra)."""
    try:
        import pygltflib
    except ImportError as err:
        raise MissingDependencyError("glTF needs pygltflib (pip install 'fdtools[export]')") from err
    return pygltflib


def _read_glb(path: Path) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the BIN chunk (None when absent) of a GLB, lengths checked before reading."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        header = fh.read(12)
        if len(header) < 12 or header[:4] != GLB_MAGIC:
            raise FormatError(path, "not a GLB file (no 'glTF' header)")
        _, declared = struct.unpack("<II", header[4:12])
        if declared > size:
            raise FormatError(path, f"header claims {declared} bytes, but the file has {size}")
        chunks: list[tuple[int, bytes]] = []
        offset = 12
        while offset + 8 <= declared:
            length, kind = struct.unpack("<II", fh.read(8))
            offset += 8
            if length > declared - offset:
                raise FormatError(path, f"chunk {len(chunks)} claims {length} bytes, but only {declared - offset} follow")
            if kind == JSON_CHUNK and length > MAX_DOCUMENT_BYTES:
                raise FormatError(path, f"JSON chunk of {length} bytes (at most {MAX_DOCUMENT_BYTES})")
            if kind in (JSON_CHUNK, BIN_CHUNK):
                chunks.append((kind, fh.read(length)))
            else:  # extension chunks are skipped, as the glTF spec asks
                fh.seek(length, 1)
            offset += length
    if not chunks or chunks[0][0] != JSON_CHUNK:
        raise FormatError(path, "GLB without a JSON chunk first")
    binary = next((data for kind, data in chunks[1:] if kind == BIN_CHUNK), None)
    return chunks[0][1], binary


def _natural(value: Any) -> bool:
    return value is None or (isinstance(value, int) and not isinstance(value, bool) and value >= 0)


def _check_structure(path: Path, document: dict) -> None:
    """The parts of a glTF this module reads have the types the spec gives them."""
    for key in GLTF_ARRAYS:
        if key in document and (not isinstance(document[key], list) or not all(isinstance(v, dict) for v in document[key])):
            raise FormatError(path, f"'{key}' is not a list of objects")
    for i, buffer in enumerate(document.get("buffers", [])):
        if not _natural(buffer.get("byteLength")):
            raise FormatError(path, f"buffer {i}: byteLength {buffer.get('byteLength')!r} is not a count of bytes")
    for i, view in enumerate(document.get("bufferViews", [])):
        for field in ("buffer", "byteOffset", "byteLength", "byteStride"):
            if not _natural(view.get(field)):
                raise FormatError(path, f"bufferView {i}: {field} {view.get(field)!r} is not a non-negative integer")


def _check_references(path: Path, doc: Any) -> None:
    for what, items in (("buffer", doc.buffers), ("image", doc.images)):
        for i, item in enumerate(items):
            uri = getattr(item, "uri", None)
            if uri is None:
                continue
            if not isinstance(uri, str):
                raise FormatError(path, f"{what} {i}: uri is not a string")
            if uri.startswith("data:"):
                if len(uri) * 3 // 4 > MAX_DATA_URI_BYTES:
                    raise FormatError(path, f"{what} {i}: a data: URI of about {len(uri) * 3 // 4} bytes (at most {MAX_DATA_URI_BYTES})")
                continue
            resolve_inside(path.parent, uri, path, f"{what} {i}")


def _buffer_bytes(path: Path, doc: Any, index: int, glb_binary: bytes | None) -> bytes:
    buffer = doc.buffers[index]
    what = f"buffer {index}"
    if buffer.uri is None:
        if index != 0 or glb_binary is None:
            raise FormatError(path, f"{what}: no uri and no GLB binary chunk")
        data = glb_binary
    elif buffer.uri.startswith("data:"):
        data = decode_data_uri(buffer.uri, path, what)
    else:
        file = resolve_inside(path.parent, buffer.uri, path, what)
        if not file.is_file():
            raise FormatError(path, f"{what}: {buffer.uri!r} not found beside the file")
        if buffer.byteLength is not None and file.stat().st_size < buffer.byteLength:
            raise FormatError(file, f"{file.stat().st_size} bytes, but {path.name} declares {buffer.byteLength}")
        data = file.read_bytes()
    if buffer.byteLength is not None and len(data) < buffer.byteLength:
        raise FormatError(path, f"{what}: {len(data)} bytes, but byteLength says {buffer.byteLength}")
    return data[: buffer.byteLength] if buffer.byteLength is not None else data


def _join_buffers(path: Path, doc: Any, glb_binary: bytes | None) -> bytes:
    """Every buffer into one binary blob (buffer 0), buffer views moved to match."""
    g = pygltflib_module()
    blob = bytearray()
    starts = []
    for index in range(len(doc.buffers)):
        while len(blob) % 4:
            blob.append(0)
        starts.append(len(blob))
        blob += _buffer_bytes(path, doc, index, glb_binary)
    for i, view in enumerate(doc.bufferViews):
        if not isinstance(view.buffer, int) or not 0 <= view.buffer < len(starts):
            raise FormatError(path, f"bufferView {i}: buffer {view.buffer} does not exist")
        view.byteOffset = starts[view.buffer] + (view.byteOffset or 0)
        view.buffer = 0
    doc.buffers = [g.Buffer(byteLength=len(blob))] if doc.buffers else []
    return bytes(blob)


def read_gltf(path: str | Path, *, buffers: bool = False) -> Any:
    """A parsed glTF/GLB document (pygltflib); FormatError naming the file when it cannot be read.

    With ``buffers``, every buffer is read (from the GLB chunk, a bounded ``data:`` URI or a file inside
    the model's folder) and joined into the document's binary blob, buffer 0 without a uri."""
    g = pygltflib_module()
    path = Path(path)
    try:
        if path.suffix.lower() == ".glb":
            text, glb_binary = _read_glb(path)
        else:
            if path.stat().st_size > MAX_DOCUMENT_BYTES:
                raise FormatError(path, f"{path.stat().st_size} bytes of glTF JSON (at most {MAX_DOCUMENT_BYTES})")
            text, glb_binary = path.read_bytes(), None
    except OSError as err:
        raise FormatError(path, f"not readable ({err.strerror or err})") from None
    document = parse_json(text, path)
    if not isinstance(document, dict):
        raise FormatError(path, "not a glTF document (the JSON is not an object)")
    _check_structure(path, document)
    try:
        doc = g.GLTF2.from_json(text, infer_missing=True)  # text already parsed within bounds above
    except Exception as err:  # dataclasses_json raises whatever a wrong field type gives
        raise FormatError(path, f"not a readable glTF document ({type(err).__name__}: {err})") from None
    _check_references(path, doc)
    if buffers:
        doc.set_binary_blob(_join_buffers(path, doc, glb_binary))
    elif glb_binary is not None:
        doc.set_binary_blob(glb_binary)
    doc._path, doc._name = path.parent, path.name
    return doc
