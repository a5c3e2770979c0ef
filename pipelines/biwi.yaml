# V-FaceDiffuser on BIWI with the paper's hyper-parameters (FaceDiffuser, MIG '23, Table of
# hyper-parameters; reference code uuembodiedsocialai/FaceDiffuser e15f350).
# Deviations from the reference code are named options; the reference value is given beside each.
version: 1
name: biwi
description: V-FaceDiffuser on BIWI (emotional sentences, CodeTalker normalisation), HuBERT base fine-tuned as in the paper.
dataset: biwi
ingest: {format: biwi, options: {normalize: codetalker}}
split: {scheme: biwi, train: train, val: val, test: test_a}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  # CNN, feature projection and transformer layers 0-1 frozen, the rest fine-tuned (paper)
  options: {freeze: paper, spec_augment: false}  # reference: SpecAugment on while fine-tuning
  cache: true
model:
  feature_dim: 512
  gru_dim: 512
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  noise_kernel_size: 9
  timestep_embedding: sinusoidal  # reference: onehot (tied to T, breaks respacing)
  fusion_norm: true
  style: onehot
  target: displacement  # reference code: absolute (noise on absolute coordinates)
  normalize: standardize  # reference: none
  output_init: zero
diffusion:
  num_train_timesteps: 500
  beta_schedule: cosine  # the reference code; the paper's table says linear
  prediction_type: sample
  variance_type: fixed_small
train:
  epochs: 50  # reference loops 51 passes
  batch_size: 8  # reference: 1
  lr: 1.0e-4
  window_frames: 150  # reference: whole sequences (null)
  loss: huber
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0}
