# V-FaceDiffuser on BIWI with fdtools' choices: the paper's architecture sizes and diffusion, trained
# on batches of random windows with standardised template-relative targets. biwi.yaml is the
# paper-exact recipe; docs/fidelity.md lists every difference.
version: 1
name: biwi-fast
description: V-FaceDiffuser on BIWI, fdtools defaults (batched windows, fp16 on CUDA, displacement targets, best checkpoint).
dataset: biwi
ingest: {format: biwi, options: {normalize: codetalker}}
split: {scheme: biwi, train: train, val: val, test: test_a}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 512
  audio_path: project
  gru_dim: 512
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  noise_kernel_size: 9
  timestep_embedding: sinusoidal
  fusion_norm: true
  style: onehot
  target: displacement
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 500, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 50
  batch_size: 8
  lr: 1.0e-4
  window_frames: 150
  windows_per_take: proportional
  loss: huber
  amp: auto
  subject_order: sorted
  val_unseen_conditions: one
  val_timesteps: 4
  seed: 0
# DDIM 10 steps: on the demo models LVE 0.94x and LBE 1.001x of full ancestral DDPM, the same as DDIM 20
# (benchmarks/bench_sampler_quality.py), and 12-14 % less compute than DDIM 20 at the paper's sizes
# (bench_sample.py --sweep); reference: ddpm over every step
sample: {scheduler: ddim, steps: 10, eta: 0.0, seed: 0, checkpoint: best, frame_count: duration}
