# B-FaceDiffuser on BEAT ARKit blendshapes (FaceDiffBeat: 256-d, 2 GRU layers, 1000 steps, 30 fps).
version: 1
name: beat
description: B-FaceDiffuser on BEAT facial blendshapes (51 ARKit channels), take-level split without clip leakage.
dataset: beat
ingest: {format: beat, options: {channels: arkit51}}
# the reference splits 10 s clips stratified by (emotion, subject), which leaks takes; beat-take keeps takes whole
split: {scheme: beat-take, train: train, val: val, test: test}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 256
  gru_dim: 256
  gru_layers: 2
  dropout: 0.3
  noise_encoder: none  # B-FaceDiffuser: raw x_t
  timestep_embedding: sinusoidal  # reference: onehot
  fusion_norm: true
  style: none
  target: absolute
  normalize: standardize  # reference: none
  output_init: default  # FaceDiffBeat keeps the default init
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 100  # the paper; the reference code defaults to 50
  batch_size: 8
  lr: 1.0e-4
  window_frames: 300  # 10 s clips, as the reference preprocessing cuts them
  motion_fps: 30  # BEAT json is 60 fps; the reference keeps every second frame
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0}
