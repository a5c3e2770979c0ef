# Bundled fdtools retarget map: ARKit-52 (+ head/eye rotations) -> Live Link Face 61.
# A source without the rotation channels (BEAT, MediaPipe) needs `--missing-sources zero`.
format: fdtools-retarget-map
version: 1
name: arkit52-to-livelink
description: ARKit-52 (Apple order, camelCase) plus the nine head/eye rotations -> the 61 Live Link Face value columns (PascalCase,
  LLF order). Blendshapes are clamped to [0, 1]; rotations pass through unchanged.
source: {name_set: arkit61}
target:
  name: livelink
  channels: [EyeBlinkLeft, EyeLookDownLeft, EyeLookInLeft, EyeLookOutLeft, EyeLookUpLeft, EyeSquintLeft, EyeWideLeft, EyeBlinkRight,
    EyeLookDownRight, EyeLookInRight, EyeLookOutRight, EyeLookUpRight, EyeSquintRight, EyeWideRight, JawForward, JawRight,
    JawLeft, JawOpen, MouthClose, MouthFunnel, MouthPucker, MouthRight, MouthLeft, MouthSmileLeft, MouthSmileRight, MouthFrownLeft,
    MouthFrownRight, MouthDimpleLeft, MouthDimpleRight, MouthStretchLeft, MouthStretchRight, MouthRollLower, MouthRollUpper,
    MouthShrugLower, MouthShrugUpper, MouthPressLeft, MouthPressRight, MouthLowerDownLeft, MouthLowerDownRight, MouthUpperUpLeft,
    MouthUpperUpRight, BrowDownLeft, BrowDownRight, BrowInnerUp, BrowOuterUpLeft, BrowOuterUpRight, CheekPuff, CheekSquintLeft,
    CheekSquintRight, NoseSneerLeft, NoseSneerRight, TongueOut, HeadYaw, HeadPitch, HeadRoll, LeftEyeYaw, LeftEyePitch, LeftEyeRoll,
    RightEyeYaw, RightEyePitch, RightEyeRoll]
mappings:
- target: EyeBlinkLeft
  sources: [eyeBlinkLeft]
  clamp: [0.0, 1.0]
- target: EyeLookDownLeft
  sources: [eyeLookDownLeft]
  clamp: [0.0, 1.0]
- target: EyeLookInLeft
  sources: [eyeLookInLeft]
  clamp: [0.0, 1.0]
- target: EyeLookOutLeft
  sources: [eyeLookOutLeft]
  clamp: [0.0, 1.0]
- target: EyeLookUpLeft
  sources: [eyeLookUpLeft]
  clamp: [0.0, 1.0]
- target: EyeSquintLeft
  sources: [eyeSquintLeft]
  clamp: [0.0, 1.0]
- target: EyeWideLeft
  sources: [eyeWideLeft]
  clamp: [0.0, 1.0]
- target: EyeBlinkRight
  sources: [eyeBlinkRight]
  clamp: [0.0, 1.0]
- target: EyeLookDownRight
  sources: [eyeLookDownRight]
  clamp: [0.0, 1.0]
- target: EyeLookInRight
  sources: [eyeLookInRight]
  clamp: [0.0, 1.0]
- target: EyeLookOutRight
  sources: [eyeLookOutRight]
  clamp: [0.0, 1.0]
- target: EyeLookUpRight
  sources: [eyeLookUpRight]
  clamp: [0.0, 1.0]
- target: EyeSquintRight
  sources: [eyeSquintRight]
  clamp: [0.0, 1.0]
- target: EyeWideRight
  sources: [eyeWideRight]
  clamp: [0.0, 1.0]
- target: JawForward
  sources: [jawForward]
  clamp: [0.0, 1.0]
- target: JawRight
  sources: [jawRight]
  clamp: [0.0, 1.0]
- target: JawLeft
  sources: [jawLeft]
  clamp: [0.0, 1.0]
- target: JawOpen
  sources: [jawOpen]
  clamp: [0.0, 1.0]
- target: MouthClose
  sources: [mouthClose]
  clamp: [0.0, 1.0]
- target: MouthFunnel
  sources: [mouthFunnel]
  clamp: [0.0, 1.0]
- target: MouthPucker
  sources: [mouthPucker]
  clamp: [0.0, 1.0]
- target: MouthRight
  sources: [mouthRight]
  clamp: [0.0, 1.0]
- target: MouthLeft
  sources: [mouthLeft]
  clamp: [0.0, 1.0]
- target: MouthSmileLeft
  sources: [mouthSmileLeft]
  clamp: [0.0, 1.0]
- target: MouthSmileRight
  sources: [mouthSmileRight]
  clamp: [0.0, 1.0]
- target: MouthFrownLeft
  sources: [mouthFrownLeft]
  clamp: [0.0, 1.0]
- target: MouthFrownRight
  sources: [mouthFrownRight]
  clamp: [0.0, 1.0]
- target: MouthDimpleLeft
  sources: [mouthDimpleLeft]
  clamp: [0.0, 1.0]
- target: MouthDimpleRight
  sources: [mouthDimpleRight]
  clamp: [0.0, 1.0]
- target: MouthStretchLeft
  sources: [mouthStretchLeft]
  clamp: [0.0, 1.0]
- target: MouthStretchRight
  sources: [mouthStretchRight]
  clamp: [0.0, 1.0]
- target: MouthRollLower
  sources: [mouthRollLower]
  clamp: [0.0, 1.0]
- target: MouthRollUpper
  sources: [mouthRollUpper]
  clamp: [0.0, 1.0]
- target: MouthShrugLower
  sources: [mouthShrugLower]
  clamp: [0.0, 1.0]
- target: MouthShrugUpper
  sources: [mouthShrugUpper]
  clamp: [0.0, 1.0]
- target: MouthPressLeft
  sources: [mouthPressLeft]
  clamp: [0.0, 1.0]
- target: MouthPressRight
  sources: [mouthPressRight]
  clamp: [0.0, 1.0]
- target: MouthLowerDownLeft
  sources: [mouthLowerDownLeft]
  clamp: [0.0, 1.0]
- target: MouthLowerDownRight
  sources: [mouthLowerDownRight]
  clamp: [0.0, 1.0]
- target: MouthUpperUpLeft
  sources: [mouthUpperUpLeft]
  clamp: [0.0, 1.0]
- target: MouthUpperUpRight
  sources: [mouthUpperUpRight]
  clamp: [0.0, 1.0]
- target: BrowDownLeft
  sources: [browDownLeft]
  clamp: [0.0, 1.0]
- target: BrowDownRight
  sources: [browDownRight]
  clamp: [0.0, 1.0]
- target: BrowInnerUp
  sources: [browInnerUp]
  clamp: [0.0, 1.0]
- target: BrowOuterUpLeft
  sources: [browOuterUpLeft]
  clamp: [0.0, 1.0]
- target: BrowOuterUpRight
  sources: [browOuterUpRight]
  clamp: [0.0, 1.0]
- target: CheekPuff
  sources: [cheekPuff]
  clamp: [0.0, 1.0]
- target: CheekSquintLeft
  sources: [cheekSquintLeft]
  clamp: [0.0, 1.0]
- target: CheekSquintRight
  sources: [cheekSquintRight]
  clamp: [0.0, 1.0]
- target: NoseSneerLeft
  sources: [noseSneerLeft]
  clamp: [0.0, 1.0]
- target: NoseSneerRight
  sources: [noseSneerRight]
  clamp: [0.0, 1.0]
- target: TongueOut
  sources: [tongueOut]
  clamp: [0.0, 1.0]
- target: HeadYaw
  sources: [headYaw]
  clamp: null
- target: HeadPitch
  sources: [headPitch]
  clamp: null
- target: HeadRoll
  sources: [headRoll]
  clamp: null
- target: LeftEyeYaw
  sources: [leftEyeYaw]
  clamp: null
- target: LeftEyePitch
  sources: [leftEyePitch]
  clamp: null
- target: LeftEyeRoll
  sources: [leftEyeRoll]
  clamp: null
- target: RightEyeYaw
  sources: [rightEyeYaw]
  clamp: null
- target: RightEyePitch
  sources: [rightEyePitch]
  clamp: null
- target: RightEyeRoll
  sources: [rightEyeRoll]
  clamp: null
