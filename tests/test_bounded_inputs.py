"""Small inputs cannot claim unbounded work: zip members, tar headers, YAML aliases, nesting, huge
integers. Each is refused with one line before the big allocation; validate names what it finds."""

from __future__ import annotations

import io
import json
import shutil
import tarfile
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdtools.errors import FormatError, StoreError
from fdtools.untrusted import archives
from fdtools.untrusted.documents import MAX_DEPTH, parse_json, parse_yaml
from tests.store_factory import rig_description, write_toy

BILLION_LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join(["*" + chr(97 + i)] * 9) + "]\n" for i in range(8))


def test_yaml_aliases_that_expand_to_a_billion_nodes_are_refused():
    with pytest.raises(FormatError, match=r"^map.yaml: YAML expands \(aliases followed\) to over"):
        parse_yaml(BILLION_LAUGHS, "map.yaml")
    assert parse_yaml("a: &x {b: 1}\nc: *x\n", "ok.yaml") == {"a": {"b": 1}, "c": {"b": 1}}  # ordinary anchors still work


@pytest.mark.parametrize("parse, text", [
    (parse_json, "[" * 100_000 + "]" * 100_000),
    (parse_json, "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)),
    (parse_yaml, "[" * 100_000 + "]" * 100_000),
    (parse_yaml, "a:\n" + "".join("  " * i + "- \n" for i in range(1, 400))),
    (parse_json, "1" + "0" * 400),
    (parse_yaml, "x: 1" + "0" * 400),
], ids=["deep-json", "just-too-deep-json", "deep-yaml", "deep-block-yaml", "huge-int-json", "huge-int-yaml"])
def test_deep_nesting_and_huge_integers_are_one_line_errors(parse, text):
    with pytest.raises(FormatError) as info:
        parse(text, "doc")
    assert str(info.value).startswith("doc: ") and "\n" not in str(info.value)


def test_a_retarget_map_of_billion_laughs_is_a_map_error(tmp_path):
    from fdtools.retarget.mapfile import RetargetMapError, load_map

    path = tmp_path / "laughs.yaml"
    path.write_text(BILLION_LAUGHS)
    with pytest.raises(RetargetMapError, match="expands"):
        load_map(path)


@settings(max_examples=30, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers(-10**12, 10**12) | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8),
                    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4), max_leaves=12))
def test_documents_within_bounds_parse_as_json_and_yaml_do(value):
    import yaml

    text = json.dumps(value)
    assert parse_json(text, "doc") == json.loads(text)
    assert parse_yaml(text, "doc") == yaml.safe_load(text)


@settings(max_examples=80, deadline=None)
@given(st.text(alphabet='[]{}:,"&*ab1 \n-', max_size=200))
def test_any_small_text_parses_or_is_a_format_error(text):
    for parse in (parse_json, parse_yaml):
        try:
            parse(text, "doc")
        except FormatError as err:
            assert str(err).startswith("doc: ") and "\n" not in str(err)


# -- zipped stores ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def packed(tmp_path_factory) -> Path:
    from fdtools.store.pack import pack_store

    root = tmp_path_factory.mktemp("zip")
    write_toy(root / "s.zarr", "rig", rig_description(), n=1)
    pack_store(root / "s.zarr", root / "s.zip")
    return root / "s.zip"


def _rewritten(packed: Path, out: Path, extra: tuple[str, bytes, int] | None) -> Path:
    with zipfile.ZipFile(packed) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info))
        if extra is not None:
            name, data, compression = extra
            dst.writestr(name, data, compress_type=compression)
    return out


@pytest.mark.parametrize("extra, needle", [
    (("../evil", b"x", zipfile.ZIP_STORED), "member '../evil' names a path outside the archive"),
    (("/abs/zarr.json", b"x", zipfile.ZIP_STORED), "names a path outside the archive"),
    (("rig/bomb", b"\0" * (8 << 20), zipfile.ZIP_DEFLATED), "more than 100:1; a zip bomb?"),
], ids=["dotdot", "absolute", "bomb"])
def test_unsafe_zip_store_is_refused_by_open_and_listed_by_validate(packed, tmp_path, extra, needle):
    from fdtools import open_store
    from fdtools.store.validate import validate_store

    path = _rewritten(packed, tmp_path / "bad.zip", extra)
    with pytest.raises(StoreError, match=needle):
        open_store(path)
    problems = validate_store(path)
    assert len(problems) == 1 and needle in problems[0] and problems[0].startswith(str(path))


def test_safe_zip_store_opens(packed):
    from fdtools import open_store

    assert archives.zip_problems(packed) == []
    with open_store(packed) as store:
        assert store.datasets == ["rig"]


def test_zip_member_that_ends_past_the_end_of_the_file(packed, tmp_path):
    import struct

    data = bytearray(packed.read_bytes())
    entry = data.rfind(b"PK\x01\x02")  # the last central directory entry; its local header offset is at +42
    data[entry + 42:entry + 46] = struct.pack("<I", len(data) + 10)
    path = tmp_path / "cut.zip"
    path.write_bytes(bytes(data))
    problems = archives.zip_problems(path)
    assert len(problems) == 1 and problems[0].endswith("ends past the end of the file (truncated?)")


# -- tar headers --------------------------------------------------------------------------------

@pytest.mark.parametrize("fmt, kind", [(tarfile.GNU_FORMAT, "GNU long-name"), (tarfile.PAX_FORMAT, "PAX")])
def test_tar_with_a_huge_long_name_header_is_refused_before_reading_it(tmp_path, fmt, kind, monkeypatch):
    monkeypatch.setattr(archives, "MAX_TAR_HEADER_BYTES", 4096)
    path = tmp_path / "e01.tar"
    with tarfile.open(path, "w", format=fmt) as tar:
        info = tarfile.TarInfo("x" * 10_000 + "/frame_001.vl")
        info.size = 3
        tar.addfile(info, io.BytesIO(b"abc"))
    with pytest.raises(archives.TarHeaderError, match=f"a {kind} header of .* bytes \\(at most 4096\\)"):
        with archives.open_tar(path) as tar:
            list(tar)
    with tarfile.open(path) as tar:  # an ordinary reader takes it (the bound is ours)
        assert len(tar.getmembers()) == 1


# -- validate -----------------------------------------------------------------------------------

@pytest.fixture
def store(tmp_path) -> Path:
    path = tmp_path / "s.zarr"
    write_toy(path, "rig", rig_description(), n=1)
    return path


@pytest.mark.parametrize("node", ["zarr.json", "rig/zarr.json", "rig/frames/zarr.json"])
def test_validate_names_a_garbage_zarr_json(store, node):
    from fdtools.store.validate import validate_store

    (store / node).write_text("{garbage")
    problems = validate_store(store)
    assert problems == [f"{store / node}: corrupt store metadata (not valid JSON at line 1 column 2: "
                        "Expecting property name enclosed in double quotes)"]


def test_validate_tells_a_write_in_progress_from_debris(store):
    from fdtools.store import DatasetWriter
    from fdtools.store.validate import validate_store, writes_in_progress
    from tests.store_factory import toy_sequences

    desc = rig_description()
    writer = DatasetWriter(store, "second", desc, provenance={})
    try:
        writer.add(next(toy_sequences(desc, 1)))
        writer.checkpoint()
        assert validate_store(store) == []
        assert writes_in_progress(store) == [f".{store.name}.second.partial"]
    finally:
        writer.close()
    assert writes_in_progress(store) == []
    assert any("incomplete write left behind" in p for p in validate_store(store))


def test_validate_lists_symlinks_leading_out(store, tmp_path):
    from fdtools.store.validate import validate_store

    secret = tmp_path / "secret"
    secret.write_bytes(b"\0" * 64)
    chunk = next(p for p in (store / "rig").rglob("c/*") if p.is_file())
    chunk.unlink()
    chunk.symlink_to(secret)
    assert validate_store(store) == [f"{chunk}: a symlink leading out of the store"]
    shutil.rmtree(store)
