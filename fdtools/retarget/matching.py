"""Name canonicalisation and matching between two channel lists (exact, canonical, then fuzzy).

Spelling families seen for the same shape: camelCase (``eyeBlinkLeft``), PascalCase
(``EyeBlinkLeft``), UPPER_SNAKE (``EYE_BLINK_LEFT``) and side suffixes (``eyeBlink_L``). A name's
*canonical key* erases the differences: the namespace (``ns:``) is dropped, a ``node.attribute`` name
(Maya's ``blendShape1.jawOpen``) stands for its attribute - except a transform attribute
(``CTRL_jaw.translateY``: there the node names the control) -, the name is split into
lower-case words at case changes, digits and separators, the first side word (``L``, ``Left``,
``lf``, ``R``, ``rt`` ..., or a misspelt ``Rigt``, which makes the key approximate: matched only
by the fuzzy stage) is pulled out wherever it stands, and ARKit names with known typos
(``mouseRight``) are first resolved through :func:`fdtools.rigs.arkit.canonical_arkit_name`.

:func:`match_names` pairs each target name with one source name, trying in turn

1. **exact**: the same string;
2. **canonical**: the same canonical key;
3. **fuzzy**: the most similar remaining source with the same side (``difflib`` ratio of the
   side-less words, at least ``cutoff``); a left shape never matches a right one.

Each source is used at most once, so a one-to-one starter map comes out; what is left unmatched is
reported, never guessed.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fdtools.rigs.arkit import canonicalize_names

DEFAULT_CUTOFF = 0.75
_WORD = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
# Maya transform attributes: in ``control.translateY`` the node part is what names the channel
_TRANSFORM_ATTRIBUTE = re.compile(r"(translate|rotate|scale)[XYZ]?|visibility")
_SIDES = {"l": "left", "left": "left", "lf": "left", "lft": "left", "r": "right", "right": "right", "rt": "right", "rgt": "right"}


@dataclass(frozen=True)
class CanonicalKey:
    """Side-less words of a name plus its side (``left``, ``right`` or ``""``)."""

    words: tuple[str, ...]
    side: str
    approximate: bool = field(default=False, compare=False)  # the side word was misspelt ("Rigt")

    @property
    def core(self) -> str:
        return "".join(self.words)

    def __str__(self) -> str:
        return " ".join(self.words) + (f" ({self.side})" if self.side else "")


def _side_of(word: str) -> tuple[str, bool] | None:
    """(``left``/``right``, misspelt?) for a side word, also misspelt ones (``rigt``, ``lefft``; ratio >= 0.85)."""
    if word in _SIDES:
        return _SIDES[word], False
    if len(word) >= 4:
        for side in ("left", "right"):
            if difflib.SequenceMatcher(None, word, side).ratio() >= 0.85:
                return side, True
    return None


def _words(name: str) -> list[str]:
    return [w.lower() for w in _WORD.findall(name)]


def canonical_key(name: str) -> CanonicalKey:
    """The spelling-independent key of ``name`` (see the module docstring)."""
    leaf = name.rsplit(":", 1)[-1].strip()
    node, dot, attribute = leaf.rpartition(".")
    if dot and node and attribute and not _TRANSFORM_ATTRIBUTE.fullmatch(attribute):
        leaf = attribute  # blendShape1.jawOpen is the jawOpen weight
    arkit, _ = canonicalize_names([leaf], rotations=True)
    if arkit[0]:
        leaf = arkit[0]  # known ARKit variant or typo: use the canonical spelling
    words = _words(leaf)
    side, approximate = "", False
    kept: list[str] = []
    for word in words:
        # the first side word wherever it stands: eyeBlink_L, L_eyeBlink, ray_ac_lf_brow
        found = _side_of(word) if not side and len(words) > 1 else None
        if found:
            side, approximate = found
        else:
            kept.append(word)
    return CanonicalKey(tuple(kept), side, approximate)


@dataclass(frozen=True)
class NameMatch:
    """How one target name was matched: source name (or None), method and similarity score."""

    target: str
    source: str | None
    method: str  # "exact", "canonical", "fuzzy" or "none"
    score: float = 0.0
    alternatives: tuple[str, ...] = ()  # runner-up sources for a fuzzy match or a miss

    def as_dict(self) -> dict:
        return {"target": self.target, "source": self.source, "method": self.method, "score": round(self.score, 3),
                "alternatives": list(self.alternatives)}


def similarity(a: CanonicalKey, b: CanonicalKey) -> float:
    """0..1 similarity of two keys; 0 when their sides differ, lowered when a side word was misspelt."""
    if a.side != b.side:
        return 0.0
    ratio = difflib.SequenceMatcher(None, a.core, b.core, autojunk=False).ratio()
    return ratio * 0.95 if a.approximate or b.approximate else ratio


def match_names(sources: Sequence[str], targets: Sequence[str], *, cutoff: float = DEFAULT_CUTOFF) -> list[NameMatch]:
    """Pair every target with at most one source (exact, then canonical, then fuzzy); target order kept."""
    found: dict[str, NameMatch] = {}
    free = list(dict.fromkeys(sources))
    for target in targets:  # 1. exact
        if target in free:
            found[target] = NameMatch(target, target, "exact", 1.0)
            free.remove(target)
    keys = {name: canonical_key(name) for name in [*free, *targets]}
    by_key: dict[CanonicalKey, list[str]] = {}
    for name in free:
        by_key.setdefault(keys[name], []).append(name)
    for target in targets:  # 2. canonical (only when exactly one free source has the key)
        if target in found:
            continue
        if keys[target].approximate:
            continue  # a misspelt side word is a guess: left to the fuzzy stage
        candidates = [s for s in by_key.get(keys[target], []) if s in free and not keys[s].approximate]
        if len(candidates) == 1:
            found[target] = NameMatch(target, candidates[0], "canonical", 1.0)
            free.remove(candidates[0])
    # 3. fuzzy: best pairs first, each source and target used once
    pairs = []
    for target in targets:
        if target in found:
            continue
        for source in free:
            score = similarity(keys[target], keys[source])
            if score >= cutoff:
                pairs.append((score, target, source))
    pairs.sort(key=lambda p: (-p[0], targets.index(p[1]), p[2]))
    for score, target, source in pairs:
        if target in found or source not in free:
            continue
        runners = tuple(s for _, t, s in pairs if t == target and s != source)[:3]
        found[target] = NameMatch(target, source, "fuzzy", score, runners)
        free.remove(source)
    result = []
    for target in targets:
        if target in found:
            result.append(found[target])
            continue
        ranked = sorted(free, key=lambda s: -similarity(keys[target], keys[s]))
        hints = tuple(s for s in ranked[:3] if similarity(keys[target], keys[s]) > 0.5)
        result.append(NameMatch(target, None, "none", 0.0, hints))
    return result


def columns_by_name(channels: Sequence[str], targets: Sequence[str]) -> np.ndarray:
    """For each target, the index of the channel that drives it by name; -1 where none does.

    Exact name first, else the one channel with the target's canonical key (never a misspelt side
    word). Several targets may take the same channel: ``browInnerUp`` drives a rig's
    ``browInnerUp_L`` and ``browInnerUp_R`` alike.
    """
    exact = {c: i for i, c in enumerate(channels)}
    by_key: dict[CanonicalKey, list[int]] = {}
    for i, c in enumerate(channels):
        by_key.setdefault(canonical_key(c), []).append(i)
    columns = []
    for name in targets:
        if name in exact:
            columns.append(exact[name])
            continue
        key = canonical_key(name)
        same = by_key.get(key, [])
        columns.append(same[0] if len(same) == 1 and not key.approximate else -1)
    return np.array(columns, dtype=np.int64)


def suggest(name: str, known: Sequence[str]) -> str | None:
    """The known name ``name`` most likely means (canonical key or fuzzy), or None."""
    key = canonical_key(name)
    same = [k for k in known if canonical_key(k) == key and not key.approximate]
    if same:
        return same[0]
    scored = sorted(((similarity(key, canonical_key(k)), k) for k in known), reverse=True)
    return scored[0][1] if scored and scored[0][0] >= DEFAULT_CUTOFF else None
