"""Multiface (facebookresearch/multiface) tracked meshes with sentence audio, formats.md §3.

Per entity (``m--YYYYMMDD--HHMM--<entity>--GHS``)::

    tracked_mesh/SEN_<words>/<frame>.bin    7306*3 float32 LE, no header (or <frame>.obj without .bin)
    tracked_mesh/E001_Neutral_Eyes_Open/    neutral capture, used as the subject's template when present
    audio/SEN_<words>.wav                   48 kHz; every 1600 samples correspond to one frame

``<frame>`` is a 6-digit *absolute* capture index: it does not start at 0 and dropped frames leave
gaps. Frames are ordered by that number; gaps are filled by linear interpolation between the two
neighbours (option ``fill_gaps``, default on; off makes such a sentence an error), listed in
``notes["gaps"]``, marked 0 in the store's validity mask, and ``timestamps`` are
``(id - first_id) / 30`` so nothing is silently compacted. Units are millimetres, 30 fps. The
``_transform.txt`` head poses are not applied (neither meshtalk nor FaceDiffuser applies them).

Topology ``meshtalk_6172`` keeps, in order, the 6172 of the 7306 vertices that MeshTalk keeps
(meshtalk utils/multiface2meshtalk.py drops a fixed set of 1134). That list is not redistributable
here, so the kept subset comes from either

* ``meshtalk_indices``: a text file with the 1134 ignored or the 6172 kept vertex ids (a list
  shorter than half the mesh is read as the ignored set), or
* ``meshtalk_template``: MeshTalk's ``face_template.obj``. The subset is then found by an
  order-preserving nearest-vertex match (:func:`match_ordered_subset`): because the conversion keeps
  vertices in their original order, the kept ids are the increasing sequence that minimises the
  summed distance to the template vertices, found exactly by dynamic programming, alternated with a
  similarity (Procrustes) alignment of the two meshes. The template is one subject's neutral
  capture, so it is matched to every entity's template frame and the closest match is kept; it is
  accepted only when its RMS residual is under half the template's median edge length (otherwise
  the correspondence would be ambiguous and ``meshtalk_indices`` is required).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import FormatError, SourceNotFoundError
from fdtools.formats.base import DatasetDescription, FormatOption, FormatReader, SourceItem, SourceSequence, check_finite, sha256_files
from fdtools.formats.common import complete_numbered_frames, frame_gaps, load_sequence_audio, vertices_option
from fdtools.formats.meshes import read_obj

MULTIFACE_VERTICES = 7306
MESHTALK_VERTICES = 6172
MULTIFACE_FPS = 30.0
SAMPLES_PER_FRAME = 1600  # at 48 kHz (facebookresearch/multiface#31)
NEUTRAL_SEGMENT = "E001_Neutral_Eyes_Open"
# FaceDiffuser data/multiface/preprocess.py: per-axis global bounds (mm, raw capture frame) scaled to [-1, 1]
FACEDIFFUSER_MINMAX: dict[str, Any] = {
    "recipe": "facediffuser_multiface", "min": [-117.798, -213.735, -177.091], "max": [125.922, 185.79601, 75.365097], "range": [-1.0, 1.0],
    "formula": "x' = 2 (x - min) / (max - min) - 1 per axis", "reference": "uuembodiedsocialai/FaceDiffuser data/multiface/preprocess.py",
}


def facediffuser_minmax(vertices: np.ndarray) -> np.ndarray:
    """The reference's global min-max scaling of (..., 3) millimetre coordinates to [-1, 1]."""
    lo, hi = np.asarray(FACEDIFFUSER_MINMAX["min"]), np.asarray(FACEDIFFUSER_MINMAX["max"])
    return (2.0 * (np.asarray(vertices, np.float64) - lo) / (hi - lo) - 1.0).astype(np.float32)

# The 13 entities in facebookresearch/multiface download_config.json order.
ENTITIES: tuple[str, ...] = (
    "002645310", "002643814", "002539136", "7889059", "002757580", "2183941", "5372021",
    "8870559", "6674443", "5067077", "002914589", "6795937", "002421669",
)  # fmt: skip

# The 50 sentences in FaceDiffuser's id order: id = position + 1 (FaceDiffuser
# data/multiface/preprocess.py sorts the names case-insensitively by their upper-case form), formats.md §3.4.
SENTENCES: tuple[str, ...] = (
    "SEN_alfalfa_is_healthy_for_you",
    "SEN_allow_each_child_to_have_an_ice_pop",
    "SEN_all_your_wishful_thinking_wont_change_that",
    "SEN_and_you_think_you_have_language_problems",
    "SEN_approach_your_interview_with_statuesque_composure",
    "SEN_are_you_looking_for_employment",
    "SEN_as_she_drove_she_thought_about_her_plan",
    "SEN_a_good_morrow_to_you_my_boy",
    "SEN_a_voice_spoke_near-at-hand",
    "SEN_both_figures_would_go_higher_in_later_years",
    "SEN_boy_youre_stirrin_early_a_sleepy_voice_said",
    "SEN_by_eating_yogurt_you_may_live_longer",
    "SEN_cliff_was_soothed_by_the_luxurious_massage",
    "SEN_did_Shawn_catch_that_big_goose_without_help",
    "SEN_do_they_make_class_biased_decisions",
    "SEN_drop_five_forms_in_the_box_before_you_go_out",
    "SEN_george_is_paranoid_about_a_future_gas_shortage",
    "SEN_go_change_your_shoes_before_you_turn_around",
    "SEN_greg_buys_fresh_milk_each_weekday_morning",
    "SEN_have_you_got_our_keys_handy",
    "SEN_however_a_boys_lively_eyes_might_rove",
    "SEN_how_do_oysters_make_pearls",
    "SEN_how_long_would_it_be_occupied",
    "SEN_how_ya_gonna_keep_em_down_on_the_farm",
    "SEN_id_rather_not_buy_these_shoes_than_be_overcharged",
    "SEN_if_dark_came_they_would_lose_her",
    "SEN_im_going_to_search_this_house",
    "SEN_its_healthier_to_cook_without_sugar",
    "SEN_jeffs_toy_go_cart_never_worked",
    "SEN_more_he_could_take_at_leisure",
    "SEN_nobody_else_showed_pleasure",
    "SEN_oh_we_managed_she_said",
    "SEN_she_always_jokes_about_too_much_garlic_in_his_food",
    "SEN_take_charge_of_choosing_her_bridesmaids_gowns",
    "SEN_thank_you_she_said_dusting_herself_off",
    "SEN_then_he_thought_me_more_perverse_than_ever",
    "SEN_theyre_going_to_louse_me_up_good",
    "SEN_theyve_never_met_you_know",
    "SEN_they_all_like_long_hot_showers",
    "SEN_they_are_both_trend_following_methods",
    "SEN_they_enjoy_it_when_I_audition",
    "SEN_they_had_slapped_their_thighs",
    "SEN_they_werent_as_well_paid_as_they_should_have_been",
    "SEN_the_small_boy_put_the_worm_on_the_hook",
    "SEN_when_she_awoke_she_was_the_ship",
    "SEN_why_buy_oil_when_you_always_use_mine",
    "SEN_why_charge_money_for_such_garbage",
    "SEN_why_put_such_a_high_value_on_being_top_dog",
    "SEN_with_each_song_he_gave_verbal_footnotes",
    "SEN_youre_boiling_milk_aint_you",
)
SENTENCE_IDS = {name: k + 1 for k, name in enumerate(SENTENCES)}

_ENTITY_RE = re.compile(r"^m--\d+--\d+--([^-]+)--GHS$")
_FRAME_RE = re.compile(r"^(\d+)\.(bin|obj)$")


def entity_of(folder_name: str) -> str | None:
    """``m--20180227--0000--6795937--GHS`` -> ``6795937``; None for other names."""
    match = _ENTITY_RE.match(folder_name)
    return match.group(1) if match else None


def read_bin(path: str | Path, n_vertices: int = MULTIFACE_VERTICES) -> np.ndarray:
    """Read a headerless float32 ``.bin`` mesh as (n_vertices, 3); the size must be exactly n*12 bytes."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FormatError(path, f"unreadable mesh file ({err})") from err
    if len(data) != 12 * n_vertices:
        raise FormatError(path, f"{len(data)} bytes, expected {12 * n_vertices} ({n_vertices} vertices x 3 float32)")
    return np.frombuffer(data, dtype="<f4").reshape(n_vertices, 3).astype(np.float32)


def list_frames(segment: Path) -> list[tuple[int, Path]]:
    """The (absolute frame id, file) pairs of a tracked_mesh segment, numerically sorted; .bin preferred."""
    by_kind: dict[str, list[tuple[int, Path]]] = {"bin": [], "obj": []}
    for path in segment.iterdir():
        match = _FRAME_RE.match(path.name)
        if match and path.is_file():
            by_kind[match.group(2)].append((int(match.group(1)), path))
    frames = by_kind["bin"] or by_kind["obj"]
    return sorted(frames)


def match_ordered_subset(template: np.ndarray, raw: np.ndarray, iterations: int = 6) -> tuple[np.ndarray, float]:
    """Find the increasing raw-vertex ids that best match each template vertex.

    Solves ``min sum_i |T_i - A(R_{m(i)})|^2`` over strictly increasing maps ``m`` exactly by dynamic
    programming on the offset ``m(i) - i`` (non-decreasing, 0..N-M), alternating with a similarity
    alignment ``A`` fitted on the current matches. Returns (kept ids (M,), RMS residual).
    """
    t = np.asarray(template, dtype=np.float64)
    r = np.asarray(raw, dtype=np.float64)
    m, n = len(t), len(r)
    if m > n:
        raise ValueError(f"template has more vertices ({m}) than the mesh ({n})")
    # Two starts: centroids matched at the same scale (same units), and at equal RMS radius (the
    # dropped vertices change the radius, so this one is only a fallback); keep the better result.
    centred = r - r.mean(0)
    radius_ratio = float(np.sqrt(((t - t.mean(0)) ** 2).sum(1).mean() / (centred**2).sum(1).mean()))
    best: tuple[np.ndarray, float] | None = None
    for scale in (1.0, radius_ratio):
        aligned = centred * scale + t.mean(0)
        kept = np.arange(m)
        for _ in range(iterations):
            new = _ordered_match(t, aligned)
            aligned = _similarity_fit(r[new], t, r)
            if np.array_equal(new, kept):
                break
            kept = new
        residual = float(np.sqrt(((t - aligned[kept]) ** 2).sum(1).mean()))
        if best is None or residual < best[1]:
            best = (kept, residual)
    assert best is not None
    return best


def _ordered_match(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    m, n = len(t), len(r)
    span = n - m + 1
    offsets = np.arange(span)
    back = np.empty((m, span), dtype=np.int32)
    best = ((r[:span] - t[0]) ** 2).sum(1)
    back[0] = offsets
    for i in range(1, m):
        running = np.minimum.accumulate(best)
        back[i] = np.maximum.accumulate(np.where(best == running, offsets, 0))
        best = running + ((r[i : i + span] - t[i]) ** 2).sum(1)
    k = int(np.argmin(best))
    kept = np.empty(m, dtype=np.int64)
    for i in range(m - 1, -1, -1):
        kept[i] = i + k
        k = int(back[i, k]) if i > 0 else k
    return kept


def _similarity_fit(src: np.ndarray, dst: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply to ``points`` the rotation+scale+translation mapping ``src`` onto ``dst`` (Umeyama)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, s, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.diag([1.0, 1.0, d])
    rot = u @ fix @ vt
    scale = float((s * np.diag(fix)).sum() / (a**2).sum())
    return (points - mu_s) @ rot.T * scale + mu_d


@lru_cache(maxsize=32)
def _match_template(template_path: str, raw_path: str, n_vertices: int) -> tuple[np.ndarray, float]:
    template, _ = read_obj(template_path)
    raw = _read_frame(Path(raw_path), n_vertices)
    try:
        return match_ordered_subset(template, raw)
    except ValueError as err:
        raise FormatError(template_path, str(err)) from err


def template_spacing(template_path: str | Path) -> float:
    """Median edge length of the template mesh (median nearest-neighbour distance without faces)."""
    vertices, faces = read_obj(template_path)
    if faces is not None and len(faces):
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        return float(np.median(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)))
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(vertices).query(vertices, k=2)
    return float(np.median(distance[:, 1]))


def _read_frame(path: Path, n_vertices: int) -> np.ndarray:
    if path.suffix == ".bin":
        return read_bin(path, n_vertices)
    vertices, _ = read_obj(path)
    if len(vertices) != n_vertices:
        raise FormatError(path, f"mesh has {len(vertices)} vertices, expected {n_vertices}")
    return vertices


class MultifaceReader(FormatReader):
    """Reader for Multiface entity folders (tracked meshes of the SEN_* sentences plus their audio)."""

    name = "multiface"
    kind = "vertex"
    description = "Multiface: m--*--<entity>--GHS/tracked_mesh/SEN_*/<frame>.bin + audio/SEN_*.wav (30 fps, mm)"
    options = (
        FormatOption(
            "topology",
            str,
            "multiface_7306",
            "keep the raw 7306-vertex topology or convert to MeshTalk's 6172",
            ("multiface_7306", "meshtalk_6172"),
        ),
        FormatOption("meshtalk_template", Path, None, "MeshTalk face_template.obj (6172 vertices): kept vertex ids are matched to it"),
        FormatOption(
            "meshtalk_indices",
            Path,
            None,
            "text file with the 1134 ignored or 6172 kept vertex ids (takes precedence over the template)",
        ),
        vertices_option(MULTIFACE_VERTICES, "the raw Multiface meshes"),
        FormatOption(
            "normalize",
            str,
            "none",
            "facediffuser_minmax: the reference's global per-axis min-max scaling to [-1, 1] (fixed bounds in mm); none: raw mm",
            ("none", "facediffuser_minmax"),
        ),
        FormatOption(
            "fill_gaps",
            bool,
            True,
            "fill dropped frames by linear interpolation, marked invalid in the store (else a sentence with dropped frames is an error)",
        ),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: Multiface root not found")
        self._n_raw = int(self.opts["vertices"])
        self._kept_ids: np.ndarray | None = None  # filled by describe(), travels to workers with the reader
        self._match_info: dict[str, Any] = {}
        if self.opts["topology"] == "meshtalk_6172" and not (self.opts["meshtalk_indices"] or self.opts["meshtalk_template"]):
            raise FormatError(self.root, "topology meshtalk_6172 needs meshtalk_indices or meshtalk_template (MeshTalk's face_template.obj)")

    @classmethod
    def detect(cls, root: Path) -> bool:
        root = Path(root)
        folders = [root] + ([p for p in root.iterdir() if p.is_dir()] if root.is_dir() else [])
        return any(entity_of(p.name) and (p / "tracked_mesh").is_dir() for p in folders)

    # ----------------------------------------------------------------- layout

    def _entities(self) -> list[tuple[str, Path]]:
        if entity_of(self.root.name) and (self.root / "tracked_mesh").is_dir():
            return [(str(entity_of(self.root.name)), self.root)]
        found = [(str(entity_of(p.name)), p) for p in sorted(self.root.iterdir()) if p.is_dir() and entity_of(p.name) and (p / "tracked_mesh").is_dir()]
        if not found:
            raise SourceNotFoundError(f"{self.root}: no Multiface entity folder (m--<date>--<time>--<entity>--GHS/tracked_mesh)")
        return found

    def _rel(self, path: Path) -> str:
        return path.relative_to(self.root).as_posix()

    def _template_frame(self, entity_dir: Path) -> tuple[Path, str]:
        neutral = entity_dir / "tracked_mesh" / NEUTRAL_SEGMENT
        if neutral.is_dir() and list_frames(neutral):
            return list_frames(neutral)[0][1], "neutral"
        for segment in sorted((entity_dir / "tracked_mesh").glob("SEN_*")):
            if segment.is_dir() and list_frames(segment):
                return list_frames(segment)[0][1], "first_sentence_frame"
        raise FormatError(entity_dir / "tracked_mesh", "no mesh frames to build the subject template from")

    def _kept(self) -> np.ndarray | None:
        """Kept raw-vertex ids for the MeshTalk topology, or None for the raw topology."""
        if self.opts["topology"] != "meshtalk_6172":
            return None
        index_file = self.opts["meshtalk_indices"]
        template = self.opts["meshtalk_template"]
        if index_file:
            expected = len(read_obj(template)[0]) if template else (MESHTALK_VERTICES if self._n_raw == MULTIFACE_VERTICES else None)
            return _kept_from_index_file(str(index_file), self._n_raw, expected)
        if self._kept_ids is None:
            self._kept_ids = self._kept_from_template(Path(template))
        return self._kept_ids

    def _kept_from_template(self, template: Path) -> np.ndarray:
        # The MeshTalk template is one subject's neutral capture: match it to every entity's template
        # frame and keep the closest. Only a match closer than half the vertex spacing is unambiguous.
        spacing = template_spacing(template)
        best: tuple[float, np.ndarray, str] | None = None
        for _, folder in self._entities():
            raw_frame, _ = self._template_frame(folder)
            kept, residual = _match_template(str(template), str(raw_frame), self._n_raw)
            if best is None or residual < best[0]:
                best = (residual, kept, self._rel(raw_frame))
            if residual < 0.1 * spacing:
                break
        assert best is not None
        residual, kept, frame = best
        if residual > 0.5 * spacing:
            raise FormatError(template, f"no subject's neutral mesh matches the template closely enough (best RMS {residual:.3g} on {frame}, vertex spacing {spacing:.3g}); pass meshtalk_indices instead")
        self._match_info = {"matched_frame": frame, "rms_residual": residual, "template_spacing": spacing}
        return kept

    # -------------------------------------------------------------- interface

    def describe(self) -> DatasetDescription:
        kept = self._kept()
        templates: dict[str, np.ndarray] = {}
        sources: dict[str, dict[str, str]] = {}
        faces = None
        for entity, folder in self._entities():
            path, kind = self._template_frame(folder)
            vertices = _read_frame(path, self._n_raw)
            check_finite(path, vertices, "template coordinates")
            templates[entity] = vertices if kept is None else vertices[kept]
            if self.opts["normalize"] == "facediffuser_minmax":
                templates[entity] = facediffuser_minmax(templates[entity])
            sources[entity] = {"file": self._rel(path), "kind": kind}
            if faces is None:
                faces = self._raw_faces(folder)
        extra: dict[str, Any] = {"template_sources": sources, "fill_gaps": bool(self.opts["fill_gaps"])}
        if kept is not None:
            template = self.opts["meshtalk_template"]
            if template:
                _, faces = read_obj(template)
                if faces is not None and faces.max() >= len(kept):
                    raise FormatError(template, f"template faces index {int(faces.max())} but only {len(kept)} vertices are kept")
            elif faces is not None:
                # No template: the raw triangles whose corners are all kept, renumbered in order.
                remap = np.full(self._n_raw, -1, dtype=np.int64)
                remap[kept] = np.arange(len(kept))
                faces = remap[faces]
                faces = faces[(faces >= 0).all(axis=1)]
            extra["meshtalk_kept_from"] = "meshtalk_indices" if self.opts["meshtalk_indices"] else "ordered nearest-vertex match to meshtalk_template"
            extra["meshtalk_ignored_ids"] = sorted(set(range(self._n_raw)) - set(kept.tolist()))
            if self._match_info:
                extra["meshtalk_match"] = dict(self._match_info)
        n_vertices = self._n_raw if kept is None else len(kept)
        topology = self.opts["topology"]
        if n_vertices != (MULTIFACE_VERTICES if kept is None else MESHTALK_VERTICES):
            topology = f"{topology.split('_')[0]}_{n_vertices}"
        minmax = self.opts["normalize"] == "facediffuser_minmax"
        return DatasetDescription(
            kind="vertex",
            fps=MULTIFACE_FPS,
            units="minmax [-1, 1]" if minmax else "mm",
            normalization=dict(FACEDIFFUSER_MINMAX) if minmax else {"recipe": "none"},
            source_format=self.name,
            coordinates="Multiface capture frame (head pose in _transform.txt not applied)",
            n_vertices=n_vertices,
            faces=faces,
            topology_id=topology,
            templates=templates,
            extra=extra,
        )

    def _raw_faces(self, entity_dir: Path) -> np.ndarray | None:
        for obj in sorted((entity_dir / "tracked_mesh").glob("*/*.obj")):
            if _FRAME_RE.match(obj.name):
                vertices, faces = read_obj(obj)
                if len(vertices) == self._n_raw:
                    return faces
        return None

    def items(self) -> list[SourceItem]:
        items = []
        for entity, folder in self._entities():
            for segment in sorted((folder / "tracked_mesh").glob("SEN_*")):
                if segment.is_dir():
                    items.append(
                        SourceItem(
                            name=f"{entity}_{segment.name}",
                            subject=entity,
                            paths=(self._rel(segment), self._rel(folder / "audio" / f"{segment.name}.wav")),
                            info=(("sentence", segment.name),),
                        )
                    )
        return sorted(items, key=lambda item: item.name)

    def load(self, item: SourceItem) -> SourceSequence:
        segment = self.root / item.paths[0]
        frames_list = list_frames(segment)
        if not frames_list:
            raise FormatError(segment, "sentence folder holds no <frame>.bin or <frame>.obj meshes")
        ids = np.array([frame_id for frame_id, _ in frames_list])
        meshes = np.stack([_read_frame(path, self._n_raw) for _, path in frames_list])
        check_finite(segment, meshes, "vertex coordinates")
        kept = self._kept()
        if kept is not None:
            meshes = meshes[:, kept]
        if self.opts["normalize"] == "facediffuser_minmax":
            meshes = facediffuser_minmax(meshes)
        notes: dict[str, Any] = {"frame_ids_first": int(ids[0]), "frame_ids_last": int(ids[-1]), "mesh_files": frames_list[0][1].suffix[1:]}
        gaps = frame_gaps(ids)
        if gaps:
            notes["gaps"] = gaps
        meshes, valid = complete_numbered_frames(segment, meshes, ids, bool(self.opts["fill_gaps"]), notes)
        if valid is not None:
            notes["interpolated_frame_ids"] = [int(i) for g in gaps for i in range(g["after"] + 1, g["before"])]
            ids = np.arange(ids[0], ids[-1] + 1)
        audio, rate = load_sequence_audio(self.root, item.paths[1], item.name)
        sentence = item.hint("sentence")
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=meshes.reshape(len(meshes), -1).astype(np.float32),
            fps=MULTIFACE_FPS,
            source_file=item.paths[0],
            source_sha256=sha256_files([p for _, p in frames_list]),
            sentence=sentence,
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            labels={"sentence": sentence, "sentence_index": SENTENCE_IDS.get(sentence)},
            timestamps=((ids - ids[0]) / MULTIFACE_FPS).astype(np.float64),
            notes=notes,
            valid=valid,
        )


@lru_cache(maxsize=8)
def _kept_from_index_file(path: str, n_raw: int, n_kept: int | None) -> np.ndarray:
    """Kept ids from a file of kept or ignored ids; a list shorter than half the mesh is the ignored set."""
    from fdtools.formats.regions import read_region_file

    ids = read_region_file(path, n_raw).indices
    kept = ids if 2 * len(ids) >= n_raw else np.setdiff1d(np.arange(n_raw), ids)
    if n_kept is not None and len(kept) != n_kept:
        raise FormatError(path, f"{len(ids)} ids leave {len(kept)} kept vertices, but the MeshTalk template has {n_kept}")
    return kept


__all__ = [
    "ENTITIES",
    "MESHTALK_VERTICES",
    "MULTIFACE_FPS",
    "MULTIFACE_VERTICES",
    "MultifaceReader",
    "SENTENCES",
    "SENTENCE_IDS",
    "entity_of",
    "list_frames",
    "match_ordered_subset",
    "read_bin",
]
