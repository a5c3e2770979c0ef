# V-FaceDiffuser on Multiface with fdtools' choices (multiface.yaml is the paper-exact recipe):
# raw millimetre coordinates, standardised with training-split statistics.
version: 1
name: multiface-fast
description: V-FaceDiffuser on Multiface, fdtools defaults (raw mm + standardisation, batched windows, best checkpoint).
dataset: multiface
ingest: {format: multiface, options: {topology: meshtalk_6172}}
split: {scheme: multiface, train: train, val: val, test: test_a}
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
  noise_encoder: conv_pool
  timestep_embedding: sinusoidal
  style: onehot
  target: displacement
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train: {epochs: 50, batch_size: 8, lr: 1.0e-4, window_frames: 180, amp: auto, subject_order: sorted, val_unseen_conditions: one, seed: 0}
# DDIM 10 steps: on the demo models LVE 0.94x and LBE 1.001x of full ancestral DDPM, the same as DDIM 20
# (benchmarks/bench_sampler_quality.py), and 12-14 % less compute than DDIM 20 at the paper's sizes
# (bench_sample.py --sweep); reference: ddpm over every step
sample: {scheduler: ddim, steps: 10, eta: 0.0, seed: 0, checkpoint: best, frame_count: duration}
