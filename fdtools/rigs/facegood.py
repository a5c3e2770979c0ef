"""The FACEGOOD "shirley" rig of FACEGOOD-Audio2Face: its 116 control names and their face-region groups.

FACEGOOD released two orders of the same 116 names: ``shirley_1015_bs_name.npy`` and
``shirley_1119_bs_name.npy``. The ``bs_value_<take>.npy`` columns of the released training data
follow the **1015** order: under it the channels that move are the symmetric ``_l``/``_r`` mouth and
jaw pairs, with equal curves on both sides, and the jaw control ``mouth_stretch_c`` follows the
loudness of the speech; under the 1119 order the same columns pair unrelated controls. FACEGOOD's own
``code/train/bs_name_1015_to_1119.py`` re-indexes 1015-ordered data into the 1119 order, which says
the same. Names are the rig's own (``mouth_stretch_c``), not ARKit's; the retarget map
``facegood116-to-arkit52`` turns them into ARKit names.

Groups come from the name's first token: ``mouth``, ``jaw``, ``tongue``, ``tooth`` and the lower
cheek shapes form the ``mouth`` region (sub-groups ``lips``, ``jaw``, ``tongue``, ``teeth``,
``cheeks``; ``mouth_stretch_c``, the jaw opener, is in ``jaw``); ``eye``, ``brow``, ``nose`` and the raised cheek the ``upper_face`` (sub-groups
``eyes``, ``brows``, ``nose``), as ARKit's groups place cheekSquint and noseSneer.
"""

from __future__ import annotations

from collections.abc import Sequence

from fdtools.rigs.groups import region_groups

FACEGOOD_FPS = 30.0

FACEGOOD_1015 = (
    "brow_lower_l", "tongue_Scale_X", "tongue_Scale__X", "tongue_Scale_Y", "tongue_Scale__Y",
    "tongue_Scale_Z", "tongue_Scale__Z", "nose_out_l", "nose_out_r", "tongue_u", "tongue_u_u",
    "cheek_suck_r", "brow_raise_d", "mouth_stretch_u", "tongue_u_d", "tooth_d_d", "tongue_d", "tooth_r",
    "tooth_d_u", "cheek_UP", "eye_blink1_l", "eye_blink1_r", "eye_blink2_l", "eye_blink2_r",
    "eye_lidTight_l", "eye_lidTight_r", "eye_shutTight_l", "eye_shutTight_r", "brow_lower_r",
    "eye_upperLidRaise_l", "eye_upperLidRaise_r", "eye_downLidRaise_l", "eye_downLidRaise_r",
    "jaw_sideways_l", "jaw_sideways_r", "jaw_thrust_c", "mouth_chew_c", "mouth_chinRaise_d",
    "mouth_chinRaise_u", "brow_raise_c", "mouth_dimple_l", "mouth_dimple_r", "mouth_funnel_dl",
    "mouth_funnel_dr", "mouth_funnel_ul", "mouth_funnel_ur", "mouth_lipCornerDepressFix_l",
    "mouth_lipCornerDepressFix_r", "mouth_lipCornerDepress_l", "mouth_lipCornerDepress_r", "brow_raise_l",
    "mouth_lipCornerPullOpen_l", "mouth_lipCornerPullOpen_r", "mouth_lipCornerPull_l",
    "mouth_lipCornerPull_r", "mouth_lipStretchOpen_l", "mouth_lipStretchOpen_r", "mouth_lipStretch_l",
    "mouth_lipStretch_r", "mouth_lowerLipDepress_l", "mouth_lowerLipDepress_r", "brow_raise_r",
    "mouth_lowerLipProtrude_c", "mouth_oh_c", "mouth_oo_c", "mouth_pressFix_c", "mouth_press_l",
    "mouth_press_r", "mouth_pucker_l", "mouth_pucker_r", "mouth_screamFix_c", "mouth_sideways_l",
    "cheek_puff_l", "mouth_sideways_r", "mouth_stretch_c", "mouth_suck_dl", "mouth_suck_dr",
    "mouth_suck_ul", "mouth_suck_ur", "mouth_upperLipRaise_l", "mouth_upperLipRaise_r", "nose_wrinkle_l",
    "nose_wrinkle_r", "cheek_puff_r", "tooth_l", "eye_lookDown1_l", "eye_lookDown2_l", "eye_lookLeft_l",
    "eye_lookRight_l", "eye_lookUp_l", "eye_lookDown1_r", "eye_lookDown2_r", "eye_lookLeft_r",
    "cheek_raise_l", "eye_lookRight_r", "eye_lookUp_r", "tongue_Rot_1X", "tongue_Rot__1X", "tongue_Rot_2X",
    "tongue_Rot__2X", "tongue_Rot_3X", "tongue_Rot__3X", "tongue_Rot_1Y", "tongue_Rot__1Y",
    "cheek_raise_r", "tongue_Rot_2Y", "tongue_Rot__2Y", "tongue_Rot_3Y", "tongue_Rot__3Y", "tongue_Rot_1Z",
    "tongue_Rot__1Z", "tongue_Rot_2Z", "tongue_Rot__2Z", "tongue_Rot_3Z", "tongue_Rot__3Z", "cheek_suck_l",
)  # fmt: skip

FACEGOOD_1119 = (
    "brow_lower_l", "tongue_Scale__X", "tongue_Scale_Y", "tongue_Scale__Y", "tongue_Scale_Z",
    "tongue_Scale__Z", "nose_out_l", "nose_out_r", "tongue_u", "tongue_u_u", "brow_raise_d",
    "cheek_suck_r", "mouth_stretch_u", "tongue_u_d", "tooth_d_d", "tongue_d", "tooth_r", "tooth_d_u",
    "cheek_UP", "eye_blink1_l", "eye_blink1_r", "eye_blink2_l", "eye_blink2_r", "eye_lidTight_l",
    "eye_lidTight_r", "eye_shutTight_l", "eye_shutTight_r", "brow_lower_r", "eye_upperLidRaise_l",
    "eye_upperLidRaise_r", "eye_downLidRaise_l", "eye_downLidRaise_r", "jaw_sideways_l", "jaw_sideways_r",
    "jaw_thrust_c", "mouth_chew_c", "mouth_chinRaise_d", "mouth_chinRaise_u", "brow_raise_c",
    "mouth_dimple_l", "mouth_dimple_r", "mouth_funnel_dl", "mouth_funnel_dr", "mouth_funnel_ul",
    "mouth_funnel_ur", "mouth_lipCornerDepressFix_l", "mouth_lipCornerDepressFix_r",
    "mouth_lipCornerDepress_l", "mouth_lipCornerDepress_r", "brow_raise_l", "mouth_lipCornerPullOpen_l",
    "mouth_lipCornerPullOpen_r", "mouth_lipCornerPull_l", "mouth_lipCornerPull_r",
    "mouth_lipStretchOpen_l", "mouth_lipStretchOpen_r", "mouth_lipStretch_l", "mouth_lipStretch_r",
    "mouth_lowerLipDepress_l", "mouth_lowerLipDepress_r", "brow_raise_r", "mouth_lowerLipProtrude_c",
    "mouth_oh_c", "mouth_oo_c", "mouth_pressFix_c", "mouth_press_l", "mouth_press_r", "mouth_pucker_l",
    "mouth_pucker_r", "mouth_screamFix_c", "mouth_sideways_l", "cheek_puff_l", "mouth_sideways_r",
    "mouth_stretch_c", "mouth_suck_dl", "mouth_suck_dr", "mouth_suck_ul", "mouth_suck_ur",
    "mouth_upperLipRaise_l", "mouth_upperLipRaise_r", "nose_wrinkle_l", "nose_wrinkle_r", "cheek_puff_r",
    "tooth_l", "eye_lookDown1_l", "eye_lookDown2_l", "eye_lookLeft_l", "eye_lookRight_l", "eye_lookUp_l",
    "eye_lookDown1_r", "eye_lookDown2_r", "eye_lookLeft_r", "eye_lookRight_r", "cheek_raise_l",
    "eye_lookUp_r", "tongue_Rot_1X", "tongue_Rot__1X", "tongue_Rot_2X", "tongue_Rot__2X", "tongue_Rot_3X",
    "tongue_Rot__3X", "tongue_Rot_1Y", "tongue_Rot__1Y", "tongue_Rot_2Y", "cheek_raise_r",
    "tongue_Rot__2Y", "tongue_Rot_3Y", "tongue_Rot__3Y", "tongue_Rot_1Z", "tongue_Rot__1Z",
    "tongue_Rot_2Z", "tongue_Rot__2Z", "tongue_Rot_3Z", "tongue_Rot__3Z", "tongue_Scale_X", "cheek_suck_l",
)  # fmt: skip

JAW_CONTROL = "mouth_stretch_c"  # opens the jaw (FACEGOOD's ARKit table maps it to jawOpen)

# first name token -> (region, sub-group); cheek shapes split by what they do
_GROUP_OF_TOKEN: dict[str, tuple[str, str]] = {
    "mouth": ("mouth", "lips"),
    "jaw": ("mouth", "jaw"),
    "tongue": ("mouth", "tongue"),
    "tooth": ("mouth", "teeth"),
    "eye": ("upper_face", "eyes"),
    "brow": ("upper_face", "brows"),
    "nose": ("upper_face", "nose"),
}
_UPPER_CHEEK = ("cheek_raise", "cheek_UP")  # squint-like shapes: upper face, as ARKit's cheekSquint


def facegood_group(name: str) -> tuple[str, str] | None:
    """(region, sub-group) of one FACEGOOD control name; None for a name outside the rig's naming."""
    if name == JAW_CONTROL:
        return ("mouth", "jaw")
    token = name.split("_", 1)[0]
    if token == "cheek":
        return ("upper_face", "cheeks") if name.startswith(_UPPER_CHEEK) else ("mouth", "cheeks")
    return _GROUP_OF_TOKEN.get(token)


def facegood_channel_groups(names: Sequence[str]) -> dict[str, list[str]]:
    """Groups over FACEGOOD control names, each list in the order of ``names``; others go to ``other``."""
    order = ("mouth", "upper_face", "lips", "jaw", "tongue", "teeth", "cheeks", "eyes", "brows", "nose", "other")
    return region_groups(names, facegood_group, order)


__all__ = ["FACEGOOD_1015", "FACEGOOD_1119", "FACEGOOD_FPS", "JAW_CONTROL", "facegood_channel_groups", "facegood_group"]
