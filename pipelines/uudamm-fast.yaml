# B-FaceDiffuser on UUDaMM with fdtools' choices (uudamm.yaml is the paper-exact recipe).
version: 1
name: uudamm-fast
description: B-FaceDiffuser on the UUDaMM Ray-rig data, fdtools defaults (projected audio, standardised targets, batched windows).
dataset: maya
ingest: {format: maya, options: {}}
split: {scheme: random, train: train, val: val, test: test, params: {by: take, ratios: [0.8, 0.1, 0.1]}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 512
  audio_path: project
  gru_dim: 1024
  gru_layers: 4
  dropout: 0.3
  noise_encoder: none
  timestep_embedding: sinusoidal
  fusion_norm: false
  style: none
  target: absolute
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train: {epochs: 100, batch_size: 8, lr: 1.0e-4, window_frames: 300, amp: auto, seed: 0}
# DDIM 10 steps: on the demo models LVE 0.94x and LBE 1.001x of full ancestral DDPM, the same as DDIM 20
# (benchmarks/bench_sampler_quality.py), and 12-14 % less compute than DDIM 20 at the paper's sizes
# (bench_sample.py --sweep); reference: ddpm over every step
sample: {scheduler: ddim, steps: 10, eta: 0.0, seed: 0, checkpoint: best, frame_count: duration}
