"""Files a file names stay inside its folder: glTF buffers/images, USD layers, store symlinks, the viewer."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fdtools.errors import FormatError, StoreError
from fdtools.untrusted import references
from fdtools.formats.gltf_file import read_gltf
from tests.consumers import running_viewer
from tests.store_factory import rig_description, write_toy

SECRET = b"root:x:0:0:secret-bytes-outside-the-model-folder"


def _gltf_with_buffer(folder: Path, uri: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "m.gltf"
    path.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 8}]}))
    return path


@pytest.fixture
def outside(tmp_path) -> Path:
    secret = tmp_path / "secret.bin"
    secret.write_bytes(SECRET)
    return secret


@pytest.mark.parametrize("uri_of", [
    lambda secret: str(secret),                      # absolute
    lambda secret: "../secret.bin",                  # climbing out
    lambda secret: "sub/%2E%2E/%2E%2E/secret.bin",   # climbing out, URL-quoted
    lambda secret: "file://" + str(secret),          # a scheme
    lambda secret: "inside.bin",                     # a symlink inside leading out
], ids=["absolute", "dotdot", "quoted-dotdot", "file-scheme", "symlink-out"])
def test_gltf_buffer_outside_the_model_folder_is_refused(tmp_path, outside, uri_of):
    folder = tmp_path / "model"
    path = _gltf_with_buffer(folder, uri_of(outside))
    (folder / "inside.bin").symlink_to(outside)
    with pytest.raises(FormatError) as info:
        read_gltf(path, buffers=True)
    assert str(info.value).startswith(f"{path}: buffer 0: ") and "\n" not in str(info.value)


def test_gltf_image_outside_the_folder_is_refused_and_a_buffer_inside_is_read(tmp_path, outside):
    folder = tmp_path / "model"
    path = _gltf_with_buffer(folder, "data.bin")
    (folder / "data.bin").write_bytes(b"12345678")
    assert bytes(read_gltf(path, buffers=True).binary_blob()) == b"12345678"
    doc = json.loads(path.read_text())
    doc["images"] = [{"uri": "../secret.bin"}]
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="image 0: .* climbs out"):
        read_gltf(path)


def test_data_uri_is_bounded_before_decoding(tmp_path, monkeypatch):
    payload = "data:application/octet-stream;base64," + base64.b64encode(b"x" * 64).decode()
    path = _gltf_with_buffer(tmp_path, payload)
    assert read_gltf(path, buffers=True).binary_blob() == b"x" * 8
    monkeypatch.setattr(references, "MAX_DATA_URI_BYTES", 16)
    monkeypatch.setattr("fdtools.formats.gltf_file.MAX_DATA_URI_BYTES", 16)
    with pytest.raises(FormatError, match="data: URI of about"):
        read_gltf(path, buffers=True)


def test_glb_claiming_a_huge_json_chunk_is_refused_before_reading(tmp_path):
    path = tmp_path / "m.glb"
    body = struct.pack("<II", 2 * 2**30, 0x4E4F534A) + b"{}  "
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    with pytest.raises(FormatError, match=r"chunk 0 claims 2147483648 bytes, but only 4 follow"):
        read_gltf(path)
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 2**31) + body)
    with pytest.raises(FormatError, match="header claims 2147483648 bytes"):
        read_gltf(path)


def test_export_model_that_names_a_file_outside_gives_one_line_and_no_output(tmp_path, outside):
    store = tmp_path / "s.zarr"
    write_toy(store, "rig", rig_description(), n=1)
    model = _gltf_with_buffer(tmp_path / "model", "../secret.bin")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "export", str(store), "--format", "glb",
                           "--model", str(model), "--out", str(out)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert proc.returncode != 0
    assert proc.stderr.strip().endswith("climbs out of the file's folder ('..')") and "Traceback" not in proc.stderr, proc.stderr
    assert not any(SECRET in p.read_bytes() for p in out.rglob("*") if p.is_file())


def test_usd_sublayer_outside_the_folder_is_refused(tmp_path):
    pytest.importorskip("pxr")
    from fdtools.retarget.rigfiles import open_usd_stage

    (tmp_path / "elsewhere.usda").write_text("#usda 1.0\n")
    folder = tmp_path / "rig"
    folder.mkdir()
    path = folder / "rig.usda"
    for sublayer in ("../elsewhere.usda", str(tmp_path / "elsewhere.usda")):
        path.write_text(f'#usda 1.0\n(\n    subLayers = [@{sublayer}@]\n)\n')
        with pytest.raises(FormatError, match="outside the file's folder"):
            open_usd_stage(path)
    (folder / "part.usda").write_text('#usda 1.0\ndef Xform "a" (references = @../elsewhere.usda@) {}\n')
    path.write_text('#usda 1.0\n(\n    subLayers = [@part.usda@]\n)\n')
    with pytest.raises(FormatError, match="part.usda composes '../elsewhere.usda'"):
        open_usd_stage(path)


@pytest.fixture(scope="module")
def rig_store(tmp_path_factory) -> Path:
    store = tmp_path_factory.mktemp("view") / "s.zarr"
    write_toy(store, "rig", rig_description(), n=1)
    return store


def test_store_with_a_chunk_symlinked_outside_is_refused(tmp_path, rig_store, outside):
    import shutil

    from fdtools import open_store

    store = tmp_path / "copy.zarr"
    shutil.copytree(rig_store, store)
    chunk = next(p for p in (store / "rig").rglob("c/*") if p.is_file())
    chunk.unlink()
    chunk.symlink_to(outside)
    with pytest.raises(StoreError, match="a symlink leading out of the store"):
        open_store(store)


def _get(url: str, host: str | None = None):
    request = urllib.request.Request(url, headers={"Host": host} if host else {})
    with urllib.request.urlopen(request, timeout=10) as answer:
        return answer.status


@pytest.fixture
def viewer(rig_store, monkeypatch):
    from fdtools.view import server as view_server

    monkeypatch.setattr(view_server.ViewerHandler, "timeout", 1)
    monkeypatch.setattr(view_server, "MAX_CONNECTIONS", 2)
    with running_viewer([rig_store], head=False) as server:
        yield server


@pytest.mark.parametrize("host", ["evil.example", "127.0.0.1.evil.example", "attacker:8765"])
def test_viewer_refuses_other_host_headers(viewer, host):
    assert _get(viewer.url + "api/catalog") == 200
    with pytest.raises(urllib.error.HTTPError) as info:
        _get(viewer.url + "api/catalog", host=host)
    assert info.value.code == 403


def test_viewer_closes_idle_connections_and_bounds_them(viewer):
    port = viewer.server_address[1]
    idle = [socket.create_connection(("127.0.0.1", port), timeout=15) for _ in range(2)]
    extra = socket.create_connection(("127.0.0.1", port), timeout=15)
    assert extra.recv(1) == b""  # over MAX_CONNECTIONS: closed at once
    for sock in idle:
        assert sock.recv(1) == b""  # idle past the handler's timeout: closed by the server
        sock.close()
    extra.close()
    assert _get(viewer.url + "api/catalog") == 200  # slots are free again


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=64), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
def test_any_glb_bytes_read_or_are_a_format_error(tmp_path, tail, declared, chunk):
    path = tmp_path / "fuzz.glb"
    path.write_bytes(b"glTF" + struct.pack("<III", 2, declared, chunk) + b"JSON" + tail)
    try:
        read_gltf(path, buffers=True)
    except FormatError as err:
        assert str(err).startswith(f"{path}: ") and "\n" not in str(err)


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=40))
def test_resolve_inside_never_leaves_the_folder(reference):
    folder = Path(__file__).resolve().parent
    try:
        target = references.resolve_inside(folder, reference, "m.gltf", "buffer 0")
    except FormatError:
        return
    assert references.is_inside(target, folder)


_GLTF_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-3, 2**33) | st.text(alphabet="./a:%", max_size=6),
                            lambda children: st.lists(children, max_size=3)
                            | st.dictionaries(st.sampled_from(["uri", "byteLength", "buffer", "byteOffset", "asset", "version"]), children, max_size=3),
                            max_leaves=10)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(["asset", "buffers", "images", "bufferViews", "meshes"]), _GLTF_VALUES, max_size=4))
def test_any_gltf_document_reads_or_is_a_format_error(tmp_path, document):
    path = tmp_path / "fuzz.gltf"
    path.write_text(json.dumps(document))
    try:
        read_gltf(path, buffers=True)
    except FormatError as err:
        assert str(err).startswith(f"{path}: ") and "\n" not in str(err)
