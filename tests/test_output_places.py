"""Outputs in the wrong place are refused in one line: a pack or an export inside a store, an --out
that is an existing file or an unwritable folder; pack leaves write debris out."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.cli import app, describe_os_error
from fdtools.errors import ConfigError
from fdtools.outputs import check_output_file, check_output_folder, enclosing_store
from fdtools.store.pack import pack_store
from fdtools.store.validate import validate_store
from tests.store_factory import rig_description, write_toy

runner = CliRunner()


@pytest.fixture
def store(tmp_path) -> Path:
    path = tmp_path / "s.zarr"
    write_toy(path, "toy", rig_description(), n=2)
    return path


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


def test_pack_into_the_store_it_zips_is_refused(store):
    before = _files(store)
    for inside in (store / "inside.zip", store / "toy" / "deeper.zip"):
        with pytest.raises(ConfigError, match="inside .*the store being read"):
            pack_store(store, inside)
    result = runner.invoke(app, ["pack", str(store), "--out", str(store / "inside.zip")])
    assert result.exit_code != 0 and "the store being read" in str(result.exception)
    assert _files(store) == before and validate_store(store) == []


def test_pack_leaves_out_partial_debris_and_locks(store, tmp_path):
    (store / ".toy.1234abcd.partial").mkdir()
    (store / ".toy.1234abcd.partial" / "zarr.json").write_text("{}")
    (store / "toy" / ".stats.partial").write_bytes(b"half")
    (store / ".writer.lock").write_bytes(b"")
    out = pack_store(store, tmp_path / "s.zip")
    names = zipfile.ZipFile(out).namelist()
    assert names and not any(".partial" in n or n.endswith(".lock") for n in names)
    assert "zarr.json" in names
    assert fdtools.open_store(out)["toy"].sequences == fdtools.open_store(store)["toy"].sequences
    assert not list(tmp_path.glob(".s.zip.partial"))


def test_export_into_a_store_is_refused_and_the_store_is_untouched(store, tmp_path):
    before = _files(store)
    for out in (store, store / "exports", store / "toy"):
        result = runner.invoke(app, ["export", str(store), "--format", "npy", "--out", str(out)])
        assert result.exit_code != 0 and "inside the store" in str(result.exception), result.output
    other = tmp_path / "other.zarr"
    write_toy(other, "toy", rig_description(), n=1)
    result = runner.invoke(app, ["export", str(store), "--format", "npy", "--out", str(other / "x")])
    assert result.exit_code != 0 and f"inside the store {other}" in str(result.exception)
    assert _files(store) == before and validate_store(store) == []
    assert runner.invoke(app, ["export", str(store), "--format", "npy", "--out", str(tmp_path / "fine")]).exit_code == 0


def test_out_an_existing_file_is_one_line(store, tmp_path):
    existing = tmp_path / "taken.txt"
    existing.write_text("keep me")
    result = runner.invoke(app, ["export", str(store), "--format", "npy", "--out", str(existing)])
    assert result.exit_code != 0 and str(result.exception) == f"--out {existing}: an existing file, not a folder"
    assert existing.read_text() == "keep me"
    with pytest.raises(ConfigError, match="an existing folder, not a file"):
        check_output_file(tmp_path)
    with pytest.raises(ConfigError, match="is a file, so nothing can be written below it"):
        check_output_folder(existing / "sub")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="permissions do not bind root")
def test_out_in_a_read_only_folder_is_one_line(store, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(ConfigError, match="cannot write in .*locked \\(permission denied\\)"):
            check_output_folder(locked / "exports")
        with pytest.raises(ConfigError, match="permission denied"):
            pack_store(store, locked / "s.zip")
    finally:
        locked.chmod(0o700)


def test_enclosing_store_finds_the_outermost_zarr_folder(store, tmp_path):
    assert enclosing_store(store / "toy" / "a" / "b") == store and enclosing_store(store) == store
    assert enclosing_store(tmp_path / "elsewhere") is None


def test_os_errors_reach_the_user_as_path_and_reason():
    assert describe_os_error(PermissionError(13, "Permission denied", "/x/y")) == "/x/y: permission denied"
    assert describe_os_error(FileExistsError(17, "File exists", "out")) == "out: already exists"
    assert describe_os_error(NotADirectoryError(20, "Not a directory", "f/g")) == "f/g: a file where a folder is needed"
