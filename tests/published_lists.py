"""The published split protocols, written out literally from the papers and reference code.

Deliberately *not* derived from :mod:`fdtools.splits.protocols`: the protocol tests compare the
package's constants against these independent copies, so an edit to a subject or sentence list in
the package fails a test. Sources (see ../shared/reference/formats.md §1.7, §2.3, §3.4-3.5):

* BIWI: FaceFormer README / main.py and CodeTalker config/BIWI/stage2.yaml (subjects), FaceFormer
  data_loader.py (sentence ranges), FaceDiffuser paper (Test-A / Test-B, 192/24/24/32).
* VOCASET: TimoBolkart/voca config_parser.py (subjects), FaceFormer data_loader.py (sentences).
* Multiface: FaceDiffuser README predict example (subject ids), data_loader.py (sentence ranges),
  data/multiface/preprocess.py (sentence ids), multiface download_config.json (entity order).
"""

BIWI_ALL_SUBJECTS = ("F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "M1", "M2", "M3", "M4", "M5", "M6")
BIWI_TRAIN_SUBJECTS = ("F2", "F3", "F4", "M3", "M4", "M5")
BIWI_TEST_B_SUBJECTS = ("F1", "F5", "F6", "F7", "F8", "M1", "M2", "M6")
# emotional sentence numbers e01..e40
BIWI_SENTENCES = {"train": range(1, 33), "val": range(33, 37), "test_a": range(37, 41), "test_b": range(37, 41)}

VOCASET_TRAIN_SUBJECTS = (
    "FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170725_00137_TA", "FaceTalk_170915_00223_TA",
    "FaceTalk_170811_03274_TA", "FaceTalk_170913_03279_TA", "FaceTalk_170904_03276_TA", "FaceTalk_170912_03278_TA",
)
VOCASET_VAL_SUBJECTS = ("FaceTalk_170811_03275_TA", "FaceTalk_170908_03277_TA")
VOCASET_TEST_SUBJECTS = ("FaceTalk_170809_00138_TA", "FaceTalk_170731_00024_TA")
VOCASET_SENTENCES = {"train": range(1, 41), "val": range(21, 41), "test": range(21, 41)}

# download_config.json order; FaceDiffuser id i = the i-th entity (the fdtools default, UNVERIFIED upstream)
MULTIFACE_ENTITIES = ("002645310", "002643814", "002539136", "7889059", "002757580", "2183941", "5372021",
                      "8870559", "6674443", "5067077", "002914589", "6795937", "002421669")
MULTIFACE_TRAIN_IDS = (2, 3, 6, 7, 9, 10, 11, 12, 13)
MULTIFACE_TEST_B_IDS = (1, 4, 5, 8)
MULTIFACE_SENTENCE_IDS = {"train": range(1, 41), "val": range(41, 46), "test_a": range(46, 51), "test_b": range(46, 51)}
# FaceDiffuser sentence id = position + 1
MULTIFACE_SENTENCES = (
    "SEN_alfalfa_is_healthy_for_you", "SEN_allow_each_child_to_have_an_ice_pop", "SEN_all_your_wishful_thinking_wont_change_that",
    "SEN_and_you_think_you_have_language_problems", "SEN_approach_your_interview_with_statuesque_composure",
    "SEN_are_you_looking_for_employment", "SEN_as_she_drove_she_thought_about_her_plan", "SEN_a_good_morrow_to_you_my_boy",
    "SEN_a_voice_spoke_near-at-hand", "SEN_both_figures_would_go_higher_in_later_years",
    "SEN_boy_youre_stirrin_early_a_sleepy_voice_said", "SEN_by_eating_yogurt_you_may_live_longer",
    "SEN_cliff_was_soothed_by_the_luxurious_massage", "SEN_did_Shawn_catch_that_big_goose_without_help",
    "SEN_do_they_make_class_biased_decisions", "SEN_drop_five_forms_in_the_box_before_you_go_out",
    "SEN_george_is_paranoid_about_a_future_gas_shortage", "SEN_go_change_your_shoes_before_you_turn_around",
    "SEN_greg_buys_fresh_milk_each_weekday_morning", "SEN_have_you_got_our_keys_handy", "SEN_however_a_boys_lively_eyes_might_rove",
    "SEN_how_do_oysters_make_pearls", "SEN_how_long_would_it_be_occupied", "SEN_how_ya_gonna_keep_em_down_on_the_farm",
    "SEN_id_rather_not_buy_these_shoes_than_be_overcharged", "SEN_if_dark_came_they_would_lose_her",
    "SEN_im_going_to_search_this_house", "SEN_its_healthier_to_cook_without_sugar", "SEN_jeffs_toy_go_cart_never_worked",
    "SEN_more_he_could_take_at_leisure", "SEN_nobody_else_showed_pleasure", "SEN_oh_we_managed_she_said",
    "SEN_she_always_jokes_about_too_much_garlic_in_his_food", "SEN_take_charge_of_choosing_her_bridesmaids_gowns",
    "SEN_thank_you_she_said_dusting_herself_off", "SEN_then_he_thought_me_more_perverse_than_ever",
    "SEN_theyre_going_to_louse_me_up_good", "SEN_theyve_never_met_you_know", "SEN_they_all_like_long_hot_showers",
    "SEN_they_are_both_trend_following_methods", "SEN_they_enjoy_it_when_I_audition", "SEN_they_had_slapped_their_thighs",
    "SEN_they_werent_as_well_paid_as_they_should_have_been", "SEN_the_small_boy_put_the_worm_on_the_hook",
    "SEN_when_she_awoke_she_was_the_ship", "SEN_why_buy_oil_when_you_always_use_mine", "SEN_why_charge_money_for_such_garbage",
    "SEN_why_put_such_a_high_value_on_being_top_dog", "SEN_with_each_song_he_gave_verbal_footnotes", "SEN_youre_boiling_milk_aint_you",
)
