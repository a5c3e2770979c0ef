# B-FaceDiffuser on UUDaMM Maya "Ray" rig controls (FaceDiffDamm: 192 channels, 4 GRU layers, 30 fps).
version: 1
name: uudamm
description: B-FaceDiffuser on the UUDaMM dyadic Ray-rig data (192 rig controls).
dataset: maya
ingest: {format: maya, options: {}}
split: {scheme: random, train: train, val: val, test: test, params: {by: take, ratios: [0.8, 0.1, 0.1]}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 512
  gru_dim: 1024  # the paper; the reference code uses feature_dim (512)
  gru_layers: 4
  dropout: 0.3
  noise_encoder: none
  timestep_embedding: sinusoidal  # FaceDiffDamm also uses sinusoidal -> MLP
  fusion_norm: false  # FaceDiffDamm has no LayerNorm
  style: none
  target: absolute
  normalize: standardize  # reference: the UUDaMM min-max scaler
  output_init: zero  # reference: normal (N(0, 1) weights and bias)
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train: {epochs: 100, batch_size: 8, lr: 1.0e-4, window_frames: 300, seed: 0}
sample: {scheduler: ddpm, steps: null, seed: 0}
