"""Reproducible dataset splits: published protocols, seeded schemes and custom split files.

::

    from fdtools.splits import split_dataset
    store = fdtools.open_store("store.zarr", mode="r+")
    result = split_dataset(store["biwi"], "biwi")           # writes scheme "biwi" into the store
    result.counts()  # {'train': 192, 'val': 24, 'test_a': 24, 'test_b': 32}

A split member is a sequence name or a window of one, ``NAME@START:STOP`` in seconds (either bound
may be empty); see :mod:`fdtools.splits.members` for the syntax and :func:`member_frame_range` /
:func:`member_sample_range` for reading a window out of a whole take.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

from fdtools.splits.schemes import (
    DEFAULT_SEED,
    Member,
    SchemeOutcome,
    SchemeParameter,
    SplitResult,
    SplitScheme,
    allocate_counts,
    available_schemes,
    format_member,
    get_scheme,
    make_split,
    member_frame_range,
    member_sample_range,
    parse_member,
    register_scheme,
)
from fdtools.splits.members import member_name
from fdtools.splits.split_file import SplitFile, load_split_file

if TYPE_CHECKING:
    from fdtools.store import Dataset

__all__ = [
    "DEFAULT_SEED",
    "Member",
    "SchemeOutcome",
    "SchemeParameter",
    "SplitFile",
    "SplitResult",
    "SplitScheme",
    "allocate_counts",
    "available_schemes",
    "format_member",
    "get_scheme",
    "load_split_file",
    "make_split",
    "member_frame_range",
    "member_sample_range",
    "member_name",
    "parse_member",
    "register_scheme",
    "split_dataset",
]


def split_dataset(
    dataset: "Dataset",
    scheme: SplitScheme | str,
    *,
    params: Mapping[str, Any] | None = None,
    seed: int | None = None,
    strict: bool = False,
    name: str | None = None,
    write: bool = True,
) -> SplitResult:
    """Apply ``scheme`` to a store dataset and (unless ``write=False``) record it in the store.

    Args:
        dataset: a dataset of a store opened with ``mode="r+"`` (``"r"`` is enough with ``write=False``).
        scheme: scheme or scheme name (:func:`available_schemes`).
        params: parameter overrides, e.g. ``{"ratios": [0.8, 0.1, 0.1], "by": "subject"}``.
        seed: seed of a seeded scheme (default :data:`DEFAULT_SEED`).
        strict: missing protocol members raise instead of warning.
        name: name the split is stored under (default: the split file's ``name``, else the scheme's).
        write: write it with ``Dataset.write_split``.

    Returns:
        The :class:`SplitResult`; ``result.notes["stored_as"]`` is the name it was written under.

    Raises:
        SplitError: see :func:`make_split`.
    """
    result = make_split(dataset.table, scheme, params=params, seed=seed, strict=strict, dataset=dataset.name)
    stored_as = name or result.notes.get("name") or result.scheme
    result.notes["stored_as"] = stored_as
    if write:
        dataset.write_split(stored_as, result.splits, params=result.record(), seed=result.seed)
    return result
