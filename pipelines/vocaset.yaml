# V-FaceDiffuser on VOCASET (README / released-checkpoint settings: 256-d, 1000 steps, 30 fps).
version: 1
name: vocaset
description: V-FaceDiffuser on VOCASET (FLAME 5023 vertices), stored at 60 fps and trained at 30 fps.
dataset: vocaset
ingest: {format: vocaset, options: {}}
split: {scheme: vocaset, train: train, val: val, test: test}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 256
  gru_dim: 256  # the paper says 512; 256 is what the checkpoint uses and does not overfit (FaceDiffuser#8)
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  timestep_embedding: sinusoidal  # reference: onehot
  style: onehot
  target: displacement  # reference: absolute
  normalize: standardize  # reference: none
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 50
  batch_size: 8
  lr: 1.0e-4
  window_frames: 180
  motion_fps: 30  # every second stored frame, as the reference loader does
  unseen_subject: null  # val/test subjects are unseen: conditioned on the first training subject
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0}
