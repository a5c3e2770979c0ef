# Bundled fdtools retarget map: Live Link Face 61 -> ARKit-52 (+ head/eye rotations).
format: fdtools-retarget-map
version: 1
name: livelink-to-arkit52
description: The 61 Live Link Face value columns -> ARKit-52 in Apple order (camelCase) plus the nine head/eye rotations.
  Blendshapes are clamped to [0, 1]; rotations pass through unchanged.
source: {name_set: livelink}
target:
  name: arkit61
  channels: [eyeBlinkLeft, eyeLookDownLeft, eyeLookInLeft, eyeLookOutLeft, eyeLookUpLeft, eyeSquintLeft, eyeWideLeft, eyeBlinkRight,
    eyeLookDownRight, eyeLookInRight, eyeLookOutRight, eyeLookUpRight, eyeSquintRight, eyeWideRight, jawForward, jawLeft,
    jawRight, jawOpen, mouthClose, mouthFunnel, mouthPucker, mouthLeft, mouthRight, mouthSmileLeft, mouthSmileRight, mouthFrownLeft,
    mouthFrownRight, mouthDimpleLeft, mouthDimpleRight, mouthStretchLeft, mouthStretchRight, mouthRollLower, mouthRollUpper,
    mouthShrugLower, mouthShrugUpper, mouthPressLeft, mouthPressRight, mouthLowerDownLeft, mouthLowerDownRight, mouthUpperUpLeft,
    mouthUpperUpRight, browDownLeft, browDownRight, browInnerUp, browOuterUpLeft, browOuterUpRight, cheekPuff, cheekSquintLeft,
    cheekSquintRight, noseSneerLeft, noseSneerRight, tongueOut, headYaw, headPitch, headRoll, leftEyeYaw, leftEyePitch, leftEyeRoll,
    rightEyeYaw, rightEyePitch, rightEyeRoll]
mappings:
- target: eyeBlinkLeft
  sources: [EyeBlinkLeft]
  clamp: [0.0, 1.0]
- target: eyeLookDownLeft
  sources: [EyeLookDownLeft]
  clamp: [0.0, 1.0]
- target: eyeLookInLeft
  sources: [EyeLookInLeft]
  clamp: [0.0, 1.0]
- target: eyeLookOutLeft
  sources: [EyeLookOutLeft]
  clamp: [0.0, 1.0]
- target: eyeLookUpLeft
  sources: [EyeLookUpLeft]
  clamp: [0.0, 1.0]
- target: eyeSquintLeft
  sources: [EyeSquintLeft]
  clamp: [0.0, 1.0]
- target: eyeWideLeft
  sources: [EyeWideLeft]
  clamp: [0.0, 1.0]
- target: eyeBlinkRight
  sources: [EyeBlinkRight]
  clamp: [0.0, 1.0]
- target: eyeLookDownRight
  sources: [EyeLookDownRight]
  clamp: [0.0, 1.0]
- target: eyeLookInRight
  sources: [EyeLookInRight]
  clamp: [0.0, 1.0]
- target: eyeLookOutRight
  sources: [EyeLookOutRight]
  clamp: [0.0, 1.0]
- target: eyeLookUpRight
  sources: [EyeLookUpRight]
  clamp: [0.0, 1.0]
- target: eyeSquintRight
  sources: [EyeSquintRight]
  clamp: [0.0, 1.0]
- target: eyeWideRight
  sources: [EyeWideRight]
  clamp: [0.0, 1.0]
- target: jawForward
  sources: [JawForward]
  clamp: [0.0, 1.0]
- target: jawLeft
  sources: [JawLeft]
  clamp: [0.0, 1.0]
- target: jawRight
  sources: [JawRight]
  clamp: [0.0, 1.0]
- target: jawOpen
  sources: [JawOpen]
  clamp: [0.0, 1.0]
- target: mouthClose
  sources: [MouthClose]
  clamp: [0.0, 1.0]
- target: mouthFunnel
  sources: [MouthFunnel]
  clamp: [0.0, 1.0]
- target: mouthPucker
  sources: [MouthPucker]
  clamp: [0.0, 1.0]
- target: mouthLeft
  sources: [MouthLeft]
  clamp: [0.0, 1.0]
- target: mouthRight
  sources: [MouthRight]
  clamp: [0.0, 1.0]
- target: mouthSmileLeft
  sources: [MouthSmileLeft]
  clamp: [0.0, 1.0]
- target: mouthSmileRight
  sources: [MouthSmileRight]
  clamp: [0.0, 1.0]
- target: mouthFrownLeft
  sources: [MouthFrownLeft]
  clamp: [0.0, 1.0]
- target: mouthFrownRight
  sources: [MouthFrownRight]
  clamp: [0.0, 1.0]
- target: mouthDimpleLeft
  sources: [MouthDimpleLeft]
  clamp: [0.0, 1.0]
- target: mouthDimpleRight
  sources: [MouthDimpleRight]
  clamp: [0.0, 1.0]
- target: mouthStretchLeft
  sources: [MouthStretchLeft]
  clamp: [0.0, 1.0]
- target: mouthStretchRight
  sources: [MouthStretchRight]
  clamp: [0.0, 1.0]
- target: mouthRollLower
  sources: [MouthRollLower]
  clamp: [0.0, 1.0]
- target: mouthRollUpper
  sources: [MouthRollUpper]
  clamp: [0.0, 1.0]
- target: mouthShrugLower
  sources: [MouthShrugLower]
  clamp: [0.0, 1.0]
- target: mouthShrugUpper
  sources: [MouthShrugUpper]
  clamp: [0.0, 1.0]
- target: mouthPressLeft
  sources: [MouthPressLeft]
  clamp: [0.0, 1.0]
- target: mouthPressRight
  sources: [MouthPressRight]
  clamp: [0.0, 1.0]
- target: mouthLowerDownLeft
  sources: [MouthLowerDownLeft]
  clamp: [0.0, 1.0]
- target: mouthLowerDownRight
  sources: [MouthLowerDownRight]
  clamp: [0.0, 1.0]
- target: mouthUpperUpLeft
  sources: [MouthUpperUpLeft]
  clamp: [0.0, 1.0]
- target: mouthUpperUpRight
  sources: [MouthUpperUpRight]
  clamp: [0.0, 1.0]
- target: browDownLeft
  sources: [BrowDownLeft]
  clamp: [0.0, 1.0]
- target: browDownRight
  sources: [BrowDownRight]
  clamp: [0.0, 1.0]
- target: browInnerUp
  sources: [BrowInnerUp]
  clamp: [0.0, 1.0]
- target: browOuterUpLeft
  sources: [BrowOuterUpLeft]
  clamp: [0.0, 1.0]
- target: browOuterUpRight
  sources: [BrowOuterUpRight]
  clamp: [0.0, 1.0]
- target: cheekPuff
  sources: [CheekPuff]
  clamp: [0.0, 1.0]
- target: cheekSquintLeft
  sources: [CheekSquintLeft]
  clamp: [0.0, 1.0]
- target: cheekSquintRight
  sources: [CheekSquintRight]
  clamp: [0.0, 1.0]
- target: noseSneerLeft
  sources: [NoseSneerLeft]
  clamp: [0.0, 1.0]
- target: noseSneerRight
  sources: [NoseSneerRight]
  clamp: [0.0, 1.0]
- target: tongueOut
  sources: [TongueOut]
  clamp: [0.0, 1.0]
- target: headYaw
  sources: [HeadYaw]
  clamp: null
- target: headPitch
  sources: [HeadPitch]
  clamp: null
- target: headRoll
  sources: [HeadRoll]
  clamp: null
- target: leftEyeYaw
  sources: [LeftEyeYaw]
  clamp: null
- target: leftEyePitch
  sources: [LeftEyePitch]
  clamp: null
- target: leftEyeRoll
  sources: [LeftEyeRoll]
  clamp: null
- target: rightEyeYaw
  sources: [RightEyeYaw]
  clamp: null
- target: rightEyePitch
  sources: [RightEyePitch]
  clamp: null
- target: rightEyeRoll
  sources: [RightEyeRoll]
  clamp: null
