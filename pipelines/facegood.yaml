version: 1
name: facegood
description: B-FaceDiffuser on FACEGOOD-Audio2Face (116 rig controls, 30 fps, real Mandarin speech), offline log-mel encoder, take-level hold-out; trains on 2 CPU cores.
dataset: facegood
ingest: {format: facegood, options: {}}
split: {scheme: take-holdout, train: train, val: val, test: test, params: {test_takes: [last], val_seconds: 10}}
audio: {encoder: logmel, options: {n_mels: 80, dim: 64, kernel_size: 9, layers: 3}, cache: true}
model:
  feature_dim: 64
  audio_path: project
  gru_dim: 128
  gru_layers: 2
  dropout: 0.1
  noise_encoder: linear
  timestep_embedding: sinusoidal
  fusion_norm: true
  style: none
  target: absolute
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 100, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 40
  batch_size: 16
  lr: 1.0e-3
  window_frames: 150
  motion_fps: 30
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddim, steps: 20, eta: 0.0, seed: 0, checkpoint: last, frame_count: duration}
