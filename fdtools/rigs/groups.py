"""Channel groups from a per-name rule: a region (``mouth``, ``upper_face``) and a sub-group per channel."""

from __future__ import annotations

from collections.abc import Callable, Sequence


def region_groups(names: Sequence[str], group_of: Callable[[str], tuple[str, str] | None], order: Sequence[str]) -> dict[str, list[str]]:
    """``{group: [names]}`` in the order of ``names``; ``group_of`` gives (region, sub-group) or None (``other``).

    Groups are listed in ``order``; groups with no member are left out.
    """
    groups: dict[str, list[str]] = {}
    for name in names:
        found = group_of(name)
        if found is None:
            groups.setdefault("other", []).append(name)
            continue
        region, sub_group = found
        groups.setdefault(region, []).append(name)
        groups.setdefault(sub_group, []).append(name)
    return {g: groups[g] for g in order if g in groups}
