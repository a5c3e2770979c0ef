# Bundled fdtools retarget map: BEAT-51 -> ARKit-52.
format: fdtools-retarget-map
version: 1
name: beat51-to-arkit52
description: BEAT-51 (ARKit without tongueOut) -> ARKit-52 in Apple order; tongueOut is held at 0.
source: {name_set: beat51}
target:
  name: arkit52
  channels: [eyeBlinkLeft, eyeLookDownLeft, eyeLookInLeft, eyeLookOutLeft, eyeLookUpLeft, eyeSquintLeft, eyeWideLeft, eyeBlinkRight,
    eyeLookDownRight, eyeLookInRight, eyeLookOutRight, eyeLookUpRight, eyeSquintRight, eyeWideRight, jawForward, jawLeft,
    jawRight, jawOpen, mouthClose, mouthFunnel, mouthPucker, mouthLeft, mouthRight, mouthSmileLeft, mouthSmileRight, mouthFrownLeft,
    mouthFrownRight, mouthDimpleLeft, mouthDimpleRight, mouthStretchLeft, mouthStretchRight, mouthRollLower, mouthRollUpper,
    mouthShrugLower, mouthShrugUpper, mouthPressLeft, mouthPressRight, mouthLowerDownLeft, mouthLowerDownRight, mouthUpperUpLeft,
    mouthUpperUpRight, browDownLeft, browDownRight, browInnerUp, browOuterUpLeft, browOuterUpRight, cheekPuff, cheekSquintLeft,
    cheekSquintRight, noseSneerLeft, noseSneerRight, tongueOut]
mappings:
- target: eyeBlinkLeft
  sources: [eyeBlinkLeft]
  clamp: [0.0, 1.0]
- target: eyeLookDownLeft
  sources: [eyeLookDownLeft]
  clamp: [0.0, 1.0]
- target: eyeLookInLeft
  sources: [eyeLookInLeft]
  clamp: [0.0, 1.0]
- target: eyeLookOutLeft
  sources: [eyeLookOutLeft]
  clamp: [0.0, 1.0]
- target: eyeLookUpLeft
  sources: [eyeLookUpLeft]
  clamp: [0.0, 1.0]
- target: eyeSquintLeft
  sources: [eyeSquintLeft]
  clamp: [0.0, 1.0]
- target: eyeWideLeft
  sources: [eyeWideLeft]
  clamp: [0.0, 1.0]
- target: eyeBlinkRight
  sources: [eyeBlinkRight]
  clamp: [0.0, 1.0]
- target: eyeLookDownRight
  sources: [eyeLookDownRight]
  clamp: [0.0, 1.0]
- target: eyeLookInRight
  sources: [eyeLookInRight]
  clamp: [0.0, 1.0]
- target: eyeLookOutRight
  sources: [eyeLookOutRight]
  clamp: [0.0, 1.0]
- target: eyeLookUpRight
  sources: [eyeLookUpRight]
  clamp: [0.0, 1.0]
- target: eyeSquintRight
  sources: [eyeSquintRight]
  clamp: [0.0, 1.0]
- target: eyeWideRight
  sources: [eyeWideRight]
  clamp: [0.0, 1.0]
- target: jawForward
  sources: [jawForward]
  clamp: [0.0, 1.0]
- target: jawLeft
  sources: [jawLeft]
  clamp: [0.0, 1.0]
- target: jawRight
  sources: [jawRight]
  clamp: [0.0, 1.0]
- target: jawOpen
  sources: [jawOpen]
  clamp: [0.0, 1.0]
- target: mouthClose
  sources: [mouthClose]
  clamp: [0.0, 1.0]
- target: mouthFunnel
  sources: [mouthFunnel]
  clamp: [0.0, 1.0]
- target: mouthPucker
  sources: [mouthPucker]
  clamp: [0.0, 1.0]
- target: mouthLeft
  sources: [mouthLeft]
  clamp: [0.0, 1.0]
- target: mouthRight
  sources: [mouthRight]
  clamp: [0.0, 1.0]
- target: mouthSmileLeft
  sources: [mouthSmileLeft]
  clamp: [0.0, 1.0]
- target: mouthSmileRight
  sources: [mouthSmileRight]
  clamp: [0.0, 1.0]
- target: mouthFrownLeft
  sources: [mouthFrownLeft]
  clamp: [0.0, 1.0]
- target: mouthFrownRight
  sources: [mouthFrownRight]
  clamp: [0.0, 1.0]
- target: mouthDimpleLeft
  sources: [mouthDimpleLeft]
  clamp: [0.0, 1.0]
- target: mouthDimpleRight
  sources: [mouthDimpleRight]
  clamp: [0.0, 1.0]
- target: mouthStretchLeft
  sources: [mouthStretchLeft]
  clamp: [0.0, 1.0]
- target: mouthStretchRight
  sources: [mouthStretchRight]
  clamp: [0.0, 1.0]
- target: mouthRollLower
  sources: [mouthRollLower]
  clamp: [0.0, 1.0]
- target: mouthRollUpper
  sources: [mouthRollUpper]
  clamp: [0.0, 1.0]
- target: mouthShrugLower
  sources: [mouthShrugLower]
  clamp: [0.0, 1.0]
- target: mouthShrugUpper
  sources: [mouthShrugUpper]
  clamp: [0.0, 1.0]
- target: mouthPressLeft
  sources: [mouthPressLeft]
  clamp: [0.0, 1.0]
- target: mouthPressRight
  sources: [mouthPressRight]
  clamp: [0.0, 1.0]
- target: mouthLowerDownLeft
  sources: [mouthLowerDownLeft]
  clamp: [0.0, 1.0]
- target: mouthLowerDownRight
  sources: [mouthLowerDownRight]
  clamp: [0.0, 1.0]
- target: mouthUpperUpLeft
  sources: [mouthUpperUpLeft]
  clamp: [0.0, 1.0]
- target: mouthUpperUpRight
  sources: [mouthUpperUpRight]
  clamp: [0.0, 1.0]
- target: browDownLeft
  sources: [browDownLeft]
  clamp: [0.0, 1.0]
- target: browDownRight
  sources: [browDownRight]
  clamp: [0.0, 1.0]
- target: browInnerUp
  sources: [browInnerUp]
  clamp: [0.0, 1.0]
- target: browOuterUpLeft
  sources: [browOuterUpLeft]
  clamp: [0.0, 1.0]
- target: browOuterUpRight
  sources: [browOuterUpRight]
  clamp: [0.0, 1.0]
- target: cheekPuff
  sources: [cheekPuff]
  clamp: [0.0, 1.0]
- target: cheekSquintLeft
  sources: [cheekSquintLeft]
  clamp: [0.0, 1.0]
- target: cheekSquintRight
  sources: [cheekSquintRight]
  clamp: [0.0, 1.0]
- target: noseSneerLeft
  sources: [noseSneerLeft]
  clamp: [0.0, 1.0]
- target: noseSneerRight
  sources: [noseSneerRight]
  clamp: [0.0, 1.0]
- target: tongueOut
  sources: []
  clamp: [0.0, 1.0]
  note: 'BEAT drops tongueOut: held at 0'
