# Bundled fdtools retarget map: ARKit-52 -> VRM 1.0 expression presets.
format: fdtools-retarget-map
version: 1
name: arkit52-to-vrm1
description: ARKit-52 -> VRM 1.0 expression presets. Visemes, blinks and gaze follow the ARKit shapes directly; the emotion
  presets are heuristic mixes (a starting point to tune per avatar).
source: {name_set: arkit52}
target:
  name: vrm1
  channels: [happy, angry, sad, relaxed, surprised, aa, ih, ou, ee, oh, blink, blinkLeft, blinkRight, lookUp, lookDown, lookLeft,
    lookRight, neutral]
mappings:
- target: happy
  sources:
  - {channel: mouthSmileLeft, weight: 0.4}
  - {channel: mouthSmileRight, weight: 0.4}
  - {channel: cheekSquintLeft, weight: 0.1}
  - {channel: cheekSquintRight, weight: 0.1}
  clamp: [0.0, 1.0]
  note: 'heuristic: smile + cheek squint'
- target: angry
  sources:
  - {channel: browDownLeft, weight: 0.35}
  - {channel: browDownRight, weight: 0.35}
  - {channel: noseSneerLeft, weight: 0.15}
  - {channel: noseSneerRight, weight: 0.15}
  clamp: [0.0, 1.0]
  note: 'heuristic: brows down + nose sneer'
- target: sad
  sources:
  - {channel: mouthFrownLeft, weight: 0.3}
  - {channel: mouthFrownRight, weight: 0.3}
  - {channel: browInnerUp, weight: 0.4}
  clamp: [0.0, 1.0]
  note: 'heuristic: frown + inner brow raise'
- target: relaxed
  sources: []
  clamp: [0.0, 1.0]
  note: 'no ARKit shape expresses it: held at 0'
- target: surprised
  sources:
  - {channel: browInnerUp, weight: 0.3}
  - {channel: browOuterUpLeft, weight: 0.2}
  - {channel: browOuterUpRight, weight: 0.2}
  - {channel: eyeWideLeft, weight: 0.15}
  - {channel: eyeWideRight, weight: 0.15}
  clamp: [0.0, 1.0]
  note: 'heuristic: brows up + eyes wide'
- target: aa
  sources: [jawOpen]
  clamp: [0.0, 1.0]
- target: ih
  sources:
  - {channel: mouthStretchLeft, weight: 0.35}
  - {channel: mouthStretchRight, weight: 0.35}
  - {channel: jawOpen, weight: 0.3}
  clamp: [0.0, 1.0]
- target: ou
  sources: [mouthPucker]
  clamp: [0.0, 1.0]
- target: ee
  sources:
  - {channel: mouthSmileLeft, weight: 0.25}
  - {channel: mouthSmileRight, weight: 0.25}
  - {channel: mouthStretchLeft, weight: 0.25}
  - {channel: mouthStretchRight, weight: 0.25}
  clamp: [0.0, 1.0]
- target: oh
  sources:
  - {channel: mouthFunnel, weight: 0.7}
  - {channel: jawOpen, weight: 0.3}
  clamp: [0.0, 1.0]
- target: blink
  sources:
  - {channel: eyeBlinkLeft, weight: 0.5}
  - {channel: eyeBlinkRight, weight: 0.5}
  clamp: [0.0, 1.0]
- target: blinkLeft
  sources: [eyeBlinkLeft]
  clamp: [0.0, 1.0]
- target: blinkRight
  sources: [eyeBlinkRight]
  clamp: [0.0, 1.0]
- target: lookUp
  sources:
  - {channel: eyeLookUpLeft, weight: 0.5}
  - {channel: eyeLookUpRight, weight: 0.5}
  clamp: [0.0, 1.0]
- target: lookDown
  sources:
  - {channel: eyeLookDownLeft, weight: 0.5}
  - {channel: eyeLookDownRight, weight: 0.5}
  clamp: [0.0, 1.0]
- target: lookLeft
  sources:
  - {channel: eyeLookOutLeft, weight: 0.5}
  - {channel: eyeLookInRight, weight: 0.5}
  clamp: [0.0, 1.0]
  note: 'the character''s left: left eye looks out, right eye looks in'
- target: lookRight
  sources:
  - {channel: eyeLookInLeft, weight: 0.5}
  - {channel: eyeLookOutRight, weight: 0.5}
  clamp: [0.0, 1.0]
  note: 'the character''s right: left eye looks in, right eye looks out'
- target: neutral
  sources: []
  clamp: [0.0, 1.0]
  note: 'the rest pose: held at 0'
