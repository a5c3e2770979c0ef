# B-FaceDiffuser on a small synthetic BEAT set: trains in a few minutes on 2 CPU cores.
#   fdtools synth beat SRC --subjects 2 --sentences 12 --seconds 8
#   fdtools ingest beat SRC --out STORE
#   fdtools split STORE --scheme random --by sequence
#   fdtools train STORE --pipeline beat-demo --out RUN
version: 1
name: beat-demo
description: B-FaceDiffuser, offline log-mel encoder, synthetic BEAT (ARKit 51), CPU-sized.
dataset: beat
synth: {format: beat, options: {subjects: 2, sentences: 12, seconds: 8.0, seed: 0}}
ingest: {format: beat, options: {}}
split: {scheme: random, train: train, val: val, test: test, params: {by: sequence}}
audio: {encoder: logmel, options: {dim: 64}, cache: true}
model:
  feature_dim: 64
  gru_dim: 128
  gru_layers: 2
  dropout: 0.1
  noise_encoder: none
  timestep_embedding: sinusoidal
  target: absolute
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 100, beta_schedule: cosine, prediction_type: sample}
train:
  epochs: 40
  batch_size: 8
  lr: 1.0e-3
  window_frames: 90
  motion_fps: 30
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddim, steps: 20, eta: 0.0, seed: 0}
