# B-FaceDiffuser on BEAT with fdtools' choices (beat.yaml is the paper-exact recipe): a take-level
# split without clip leakage, projected audio, standardised targets, batched windows.
version: 1
name: beat-fast
description: B-FaceDiffuser on BEAT (speakers 2,4,6,8, English speech), take-level split, fdtools defaults.
dataset: beat
ingest: {format: beat, options: {channels: arkit51}}
split: {scheme: beat-take, train: train, val: val, test: test, params: {speakers: [2, 4, 6, 8], types: [0]}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 256
  audio_path: project
  gru_dim: 256
  gru_layers: 2
  dropout: 0.3
  noise_encoder: none
  timestep_embedding: sinusoidal
  fusion_norm: true
  style: none
  target: absolute
  normalize: standardize
  output_init: default
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train: {epochs: 100, batch_size: 8, lr: 1.0e-4, window_frames: 300, motion_fps: 30, amp: auto, seed: 0}
# DDIM 10 steps: on the demo models LVE 0.94x and LBE 1.001x of full ancestral DDPM, the same as DDIM 20
# (benchmarks/bench_sampler_quality.py), and 12-14 % less compute than DDIM 20 at the paper's sizes
# (bench_sample.py --sweep); reference: ddpm over every step
sample: {scheduler: ddim, steps: 10, eta: 0.0, seed: 0, checkpoint: best, frame_count: duration}
