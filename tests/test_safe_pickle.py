"""The restricted unpickler admits dict-of-numpy dataset pickles and nothing that can run code."""

from __future__ import annotations

import io
import os
import pickle
import struct

import numpy as np
import pytest

from fdtools.errors import FormatError, UnsafePickleError
from fdtools.formats.safe_pickle import safe_load, safe_loads


def _write(path, obj, protocol=2):
    with open(path, "wb") as fh:
        pickle.dump(obj, fh, protocol=protocol)
    return path


@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_dict_of_numpy_round_trips(tmp_path, protocol):
    payload = {
        "FaceTalk_170728_03272_TA": {
            "sentence01": {"audio": np.arange(-5, 5, dtype=np.int16), "sample_rate": 22000},
        },
        "template": np.linspace(0, 1, 12, dtype=np.float32).reshape(4, 3),
        "scalar": np.float64(2.5),
        "misc": (1, 2.0, "x", b"raw", {3, 4}, frozenset({5}), None, True, [complex(1, 2)]),
        "index": {0: 10, 1: 11},
    }
    loaded = safe_load(_write(tmp_path / "p.pkl", payload, protocol))
    inner = loaded["FaceTalk_170728_03272_TA"]["sentence01"]
    assert inner["audio"].dtype == np.int16
    np.testing.assert_array_equal(inner["audio"], np.arange(-5, 5))
    assert inner["sample_rate"] == 22000
    np.testing.assert_array_equal(loaded["template"], payload["template"])
    assert loaded["template"].dtype == np.float32
    assert loaded["scalar"] == 2.5 and isinstance(loaded["scalar"], np.float64)
    assert loaded["misc"] == payload["misc"]
    assert loaded["index"] == {0: 10, 1: 11}


def test_python2_style_numpy_pickle_with_str_payload():
    """A protocol-2 ndarray pickle as Python 2 numpy wrote it: numpy.core names, str (U) payloads."""
    data = struct.pack("<2f", 1.5, -2.25)
    blob = (
        b"\x80\x02"
        b"cnumpy.core.multiarray\n_reconstruct\n"
        b"cnumpy\nndarray\n"
        b"K\x00\x85U\x01b\x87R"
        b"(K\x01K\x02\x85"
        b"cnumpy\ndtype\nU\x02f4K\x00K\x01\x87R"
        b"(K\x03U\x01<NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"
        b"\x89U\x08" + data + b"tb."
    )
    wrapped = b"\x80\x02}U\x05vertsq\x00" + blob[2:-1] + b"s."
    array = safe_loads(blob)
    np.testing.assert_array_equal(array, np.array([1.5, -2.25], dtype=np.float32))
    assert safe_loads(wrapped)["verts"].dtype == np.float32


class _RunsCommand:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class _CallsEval:
    def __reduce__(self):
        return (eval, ("__import__('os').getcwd()",))


def test_os_system_pickle_is_rejected_and_does_not_run(tmp_path):
    marker = tmp_path / "pwned"
    path = _write(tmp_path / "evil.pkl", {"templates": _RunsCommand(marker)})
    with pytest.raises(UnsafePickleError) as info:
        safe_load(path)
    assert not marker.exists()
    message = str(info.value)
    assert str(path) in message and "system" in message
    assert "\n" not in message
    assert isinstance(info.value, FormatError)  # --skip-bad treats it like any malformed source file


def test_eval_and_other_globals_are_rejected(tmp_path):
    with pytest.raises(UnsafePickleError, match="builtins.eval"):
        safe_load(_write(tmp_path / "eval.pkl", _CallsEval()))
    with pytest.raises(UnsafePickleError, match="collections.Counter"):
        safe_load(_write(tmp_path / "counter.pkl", __import__("collections").Counter("ab")))


def test_truncated_and_garbage_files_are_format_errors(tmp_path):
    good = _write(tmp_path / "good.pkl", {"a": np.zeros(100)})
    truncated = tmp_path / "truncated.pkl"
    truncated.write_bytes(good.read_bytes()[:40])
    with pytest.raises(FormatError, match="truncated.pkl"):
        safe_load(truncated)
    garbage = tmp_path / "garbage.pkl"
    garbage.write_bytes(b"this is not a pickle at all")
    with pytest.raises(FormatError, match="garbage.pkl"):
        safe_load(garbage)


def test_file_object_and_missing_path(tmp_path):
    buffer = io.BytesIO(pickle.dumps({"k": np.ones(3)}, protocol=2))
    assert safe_load(buffer)["k"].sum() == 3
    with pytest.raises(FileNotFoundError):
        safe_load(tmp_path / "absent.pkl")
