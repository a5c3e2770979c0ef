# V-FaceDiffuser on Multiface (MeshTalk 6172-vertex topology, 30 fps).
version: 1
name: multiface
description: V-FaceDiffuser on Multiface, FaceDiffuser split (9 seen subjects; test_a seen, test_b unseen).
dataset: multiface
ingest: {format: multiface, options: {topology: meshtalk_6172}}
split: {scheme: multiface, train: train, val: val, test: test_a}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 256
  gru_dim: 256
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  timestep_embedding: sinusoidal  # reference: onehot
  style: onehot
  target: displacement  # reference: absolute
  normalize: standardize  # reference: none (global min-max to [-1, 1] at preprocessing)
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train: {epochs: 50, batch_size: 8, lr: 1.0e-4, window_frames: 180, seed: 0}
sample: {scheduler: ddpm, steps: null, seed: 0}
