# B-FaceDiffuser on BEAT ARKit blendshapes, paper-exact (FaceDiffBeat: raw 1536-d audio + raw 51-d x_t
# + 256-d one-hot timestep embedding = 1843-d LayerNorm'd GRU input, 2 GRU layers, 1000 steps, 30 fps).
# Speakers 2, 4, 6, 8, English speech, 10 s clips split at clip level as the reference (leaky; the
# leak-free take-level recipe is beat-fast.yaml). Option-by-option record: docs/fidelity.md.
version: 1
name: beat
description: B-FaceDiffuser on BEAT as in the paper (speakers 2,4,6,8, English speech, 10 s clips, reference clip-level split, seed 42).
dataset: beat
ingest: {format: beat, options: {channels: arkit51, speakers: "2,4,6,8", languages: en, types: speech}}  # the paper: BEAT-16h English speech
# reference: 10 s clips, train_test_split stratified on (emotion, speaker), random_state 42; clips of
# one take land in different splits (fdtools: beat-take keeps takes whole)
split: {scheme: beat-clip, train: train, val: val, test: test, params: {speakers: [2, 4, 6, 8], types: [0], clip_seconds: 10}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}  # reference: SpecAugment on while fine-tuning
  cache: true
model:
  feature_dim: 256
  audio_path: raw  # reference: raw 1536-d features into the GRU (1536 + 51 + 256 = 1843); fdtools: project
  gru_dim: 256
  gru_layers: 2
  dropout: 0.3
  noise_encoder: none  # B-FaceDiffuser: raw x_t
  timestep_embedding: onehot  # reference FaceDiffBeat; fdtools: sinusoidal
  fusion_norm: true  # LayerNorm(1843)
  style: none
  target: absolute
  normalize: none  # reference; fdtools: standardize
  output_init: default  # FaceDiffBeat keeps the default init
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 100  # the paper; the reference code defaults to 50 (51 passes)
  batch_size: 1  # reference; fdtools: 8
  lr: 1.0e-4
  window_frames: null  # reference: each 10 s clip whole (300 frames at 30 fps)
  windows_per_take: one
  motion_fps: 30  # BEAT json is 60 fps; the reference keeps every second frame
  amp: "off"  # reference: fp32
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0, checkpoint: last, frame_count: reference}  # reference: last epoch, int(N/16000*fps) - 1 frames
evaluate: {rig_fdd: summed}  # reference blendshape script: std over time of the sum over upper channels of x^2
