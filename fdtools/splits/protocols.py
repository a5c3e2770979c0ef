"""Member lists of the published split protocols, as constants.

Every list here is copied from the repository or paper cited next to it (see the fdtools reference
``formats.md`` §1.7, §2.2, §3.4–3.5, §4.1 and §4.5 for the revisions read). The scheme functions in
:mod:`fdtools.splits.schemes` turn these constants into sequence lists; nothing here reads data.
Sentence ranges are inclusive ``(first, last)`` pairs.
"""

from __future__ import annotations

# --- BIWI ------------------------------------------------------------------------------------------
# Subjects of the corpus: CodeTalker BIWI/data_preprocess/creatDataset_BIWI.m.
BIWI_SUBJECTS: tuple[str, ...] = (
    "F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "M1", "M2", "M3", "M4", "M5", "M6",
)  # fmt: skip
BIWI_SENTENCES_PER_MODE = 40  # 01..40 neutral, e01..e40 emotional

# FaceFormer / CodeTalker / FaceDiffuser protocol over the emotional sentences only.
# Subjects: FaceFormer README + main.py, CodeTalker config/BIWI/stage2.yaml; ranges: FaceFormer
# data_loader.py (identical in CodeTalker dataset/data_loader.py and FaceDiffuser data_loader.py);
# Test-A / Test-B naming and the 192/24/24/32 counts: the FaceDiffuser paper (Stan et al. 2023).
BIWI_SEEN_SUBJECTS: tuple[str, ...] = ("F2", "F3", "F4", "M3", "M4", "M5")
BIWI_UNSEEN_SUBJECTS: tuple[str, ...] = ("F1", "F5", "F6", "F7", "F8", "M1", "M2", "M6")
BIWI_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 32),
    "val": (33, 36),
    "test_a": (37, 40),
    "test_b": (37, 40),
}

# FaceXHuBERT split: every subject in every split, neutral and emotional sentences. In FaceXHuBERT's
# own numbering train = 1-36 and 41-76, val = 37-38 and 77-78, test = 39-40 and 79-80 (galib360/
# FaceXHuBERT data_loader.py and README), i.e. the same per-mode ranges for 01..40 and e01..e40.
FACEXHUBERT_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 36),
    "val": (37, 38),
    "test": (39, 40),
}

# --- VOCASET ---------------------------------------------------------------------------------------
# TimoBolkart/voca config_parser.py (same lists in FaceFormer main.py defaults and CodeTalker
# config/vocaset/stage2.yaml); sentence ranges from FaceFormer data_loader.py.
VOCASET_TRAIN_SUBJECTS: tuple[str, ...] = (
    "FaceTalk_170728_03272_TA",
    "FaceTalk_170904_00128_TA",
    "FaceTalk_170725_00137_TA",
    "FaceTalk_170915_00223_TA",
    "FaceTalk_170811_03274_TA",
    "FaceTalk_170913_03279_TA",
    "FaceTalk_170904_03276_TA",
    "FaceTalk_170912_03278_TA",
)
VOCASET_VAL_SUBJECTS: tuple[str, ...] = ("FaceTalk_170811_03275_TA", "FaceTalk_170908_03277_TA")
VOCASET_TEST_SUBJECTS: tuple[str, ...] = ("FaceTalk_170809_00138_TA", "FaceTalk_170731_00024_TA")
VOCASET_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 40),
    "val": (21, 40),
    "test": (21, 40),
}

# --- Multiface -------------------------------------------------------------------------------------
# The 13 entities in facebookresearch/multiface download_config.json order. FaceDiffuser calls its
# subjects "1".."13"; which entity is which id is UNVERIFIED (its preprocess.py numbers subjects with
# a running counter, probably in directory-listing order). fdtools maps id i to the i-th entity of
# this list by default; the ``entity_order`` parameter of the ``multiface`` scheme overrides it.
MULTIFACE_ENTITIES: tuple[str, ...] = (
    "002645310", "002643814", "002539136", "7889059", "002757580", "2183941", "5372021",
    "8870559", "6674443", "5067077", "002914589", "6795937", "002421669",
)  # fmt: skip

# The 50 sentences in FaceDiffuser's id order: id = position + 1 (FaceDiffuser
# data/multiface/preprocess.py sorts the names case-insensitively by their upper-case form).
MULTIFACE_SENTENCES: tuple[str, ...] = (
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

# FaceDiffuser split (README predict example for the subject lists, data_loader.py for the ranges).
MULTIFACE_SEEN_IDS: tuple[int, ...] = (2, 3, 6, 7, 9, 10, 11, 12, 13)
MULTIFACE_UNSEEN_IDS: tuple[int, ...] = (1, 4, 5, 8)
MULTIFACE_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 40),
    "val": (41, 45),
    "test_a": (46, 50),
    "test_b": (46, 50),
}

# --- BEAT ------------------------------------------------------------------------------------------
# Official English split, PantoMatrix/BEAT README "Train/val/test split" (ratio 2880:500:500 min).
# Type 0 = English speech ("S" ids 1-118), type 1 = English conversation ("C" ids 1-12).
BEAT_SPEECH_TYPE = 0
BEAT_CONVERSATION_TYPE = 1
BEAT_FOUR_HOUR_SPEAKERS: tuple[int, ...] = (1, 2, 3, 4, 6, 7, 8, 9, 11, 21)
BEAT_ONE_HOUR_SPEAKERS: tuple[int, ...] = (5, 10, 12, 13, 14, 15, 16, 17, 18, 19, 20, 22, 23, 24, 25, 26, 27, 28, 29, 30)

_EMOTION_FIRST_IDS = (65, 73, 81, 87, 95, 103, 111)  # the first id of each emotional block


def _ids(*ranges: tuple[int, int] | int) -> tuple[int, ...]:
    out: list[int] = []
    for r in ranges:
        out.extend(range(r[0], r[1] + 1) if isinstance(r, tuple) else [r])
    return tuple(out)


# Whole takes per split: {split: {type: ids}}.
BEAT_FOUR_HOUR_SPLIT: dict[str, dict[int, tuple[int, ...]]] = {
    "train": {
        0: _ids((9, 56), (66, 71), (74, 79), (82, 85), (88, 93), (96, 101), (104, 109), (112, 117)),
        1: _ids((2, 11)),
    },
    "val": {0: _ids((57, 64), 72, 80, 86, 94, 102, 110, 118), 1: _ids(12)},
    "test": {0: _ids((1, 8), *_EMOTION_FIRST_IDS), 1: _ids(1)},
}
BEAT_ONE_HOUR_SPLIT: dict[str, dict[int, tuple[int, ...]]] = {
    "train": {0: _ids((9, 16), 66, 74, 82, 88, 96, 104, 112, 118), 1: _ids(2, 3)},
    "val": {0: _ids((5, 8)), 1: ()},
    "test": {0: _ids((1, 4)), 1: ()},
}
# Speaker 29 also has conversations 0 and 4 in train.
BEAT_EXTRA_TRAIN: dict[int, dict[int, tuple[int, ...]]] = {29: {1: (0, 4)}}
# 1-hour speakers: the first half ("_a") of these takes is test, the second half ("_b") val.
BEAT_ONE_HOUR_HALVED: dict[int, tuple[int, ...]] = {0: _EMOTION_FIRST_IDS, 1: (1,)}
# Where the halves are cut, seconds (PantoMatrix scripts/BEAT_2022 preprocessing.ipynb cut_sequence).
BEAT_HALF_CUT_SECONDS: dict[int, float] = {0: 30.0, 1: 300.0}
BEAT_HALF_SPLITS = {"a": "test", "b": "val"}

# Speech emotion by take id, inclusive ranges (BEAT README). FaceDiffuser beat_split.py tests
# ``a <= id < b`` and so labels the last id of each block neutral; this table does not.
BEAT_EMOTION_RANGES: tuple[tuple[int, int, str], ...] = (
    (0, 64, "neutral"),
    (65, 72, "happiness"),
    (73, 80, "anger"),
    (81, 86, "sadness"),
    (87, 94, "contempt"),
    (95, 102, "surprise"),
    (103, 110, "fear"),
    (111, 118, "disgust"),
)


def beat_emotion_for_id(take_type: int, take_id: int) -> str | None:
    """Emotion of a BEAT take id per the README (conversations are neutral); None when out of range."""
    if take_type % 2 == 1:
        return "neutral"
    for first, last, emotion in BEAT_EMOTION_RANGES:
        if first <= take_id <= last:
            return emotion
    return None
