"""Training subjects: their one-hot order and the conditions unseen subjects are validated under.

The reference numbers its one-hot style vectors in the order its command line lists the training
subjects (``--train_subjects "2 3 6 7 9 10 11 12 13"`` for Multiface), and validates a sequence of an
unseen subject under every training subject's condition. fdtools defaults to sorted names and one
condition (``train.unseen_subject``); both reference behaviours are options
(``train.subject_order: listed``, ``train.val_unseen_conditions: all``).
"""

from __future__ import annotations

from typing import Any, Callable, Iterator

import torch

from fdtools.errors import ConfigError


def order_training_subjects(subjects: list[str], split_info: dict[str, Any], order: str,
                            warn: Callable[[str], None] | None = None) -> list[str]:
    """``subjects`` in one-hot order: sorted, or as the split scheme lists them.

    ``split_info`` is :meth:`fdtools.store.Dataset.split_info`; the published schemes record their
    listed training subjects in ``params.notes.train_subjects``.

    Training subjects the scheme does not list follow, sorted. A scheme that lists none (``random``,
    split files) falls back to sorted names with a warning.
    """
    ordered = sorted(subjects)
    if order == "sorted":
        return ordered
    if order != "listed":
        raise ConfigError(f"train.subject_order must be 'sorted' or 'listed', got {order!r}")
    record = split_info.get("params") or {}
    listed = list((record.get("notes") or {}).get("train_subjects") or [])
    if not listed:
        if warn:
            warn(f"split scheme {record.get('scheme', '?')!r} lists no training subjects; one-hot order falls back to sorted names")
        return ordered
    present = set(subjects)
    head = [s for s in dict.fromkeys(listed) if s in present]
    return head + [s for s in ordered if s not in set(head)]


def validation_conditions(subject: torch.Tensor, seen: torch.Tensor, n_subjects: int, all_conditions: bool) -> Iterator[tuple[torch.Tensor, list[float]]]:
    """(subject indices, per-item loss weights) for each validation pass of one batch.

    With ``all_conditions`` an unseen item is scored under every training subject, each pass weighing
    it ``1 / n_subjects``, so every item still counts once; seen items are scored once, under their
    own subject. Otherwise a single pass with the batch's subjects (unseen items: the fallback).
    """
    seen_list = [bool(s) for s in seen.tolist()]
    if not all_conditions or all(seen_list) or n_subjects <= 1:
        yield subject, [1.0] * len(seen_list)
        return
    for s in range(n_subjects):
        conditioned = torch.where(seen.to(subject.device), subject, torch.full_like(subject, s))
        yield conditioned, [(0.0 if s else 1.0) if is_seen else 1.0 / n_subjects for is_seen in seen_list]
