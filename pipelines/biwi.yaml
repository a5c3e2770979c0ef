# V-FaceDiffuser on BIWI, paper-exact: the paper's hyper-parameters (FaceDiffuser, MIG '23) and, where
# the paper is silent, the reference code (uuembodiedsocialai/FaceDiffuser e15f350). Every setting that
# changes results is at the reference value; fdtools' own choices are in biwi-fast.yaml. The full
# option-by-option record is docs/fidelity.md (a test keeps it and this file in agreement).
version: 1
name: biwi
description: V-FaceDiffuser on BIWI as in the paper (emotional sentences, CodeTalker normalisation, reference training and sampling).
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
  audio_path: project  # V-FaceDiffuser projects audio to feature_dim (reference)
  gru_dim: 512
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  noise_kernel_size: 9
  timestep_embedding: onehot  # reference; fdtools: sinusoidal (respacing-safe)
  fusion_norm: true
  style: onehot
  target: absolute  # reference code (noise on absolute coordinates); fdtools: displacement
  normalize: none  # reference; fdtools: standardize
  output_init: zero
diffusion:
  num_train_timesteps: 500
  beta_schedule: cosine  # the reference code; the paper's table says linear
  prediction_type: sample
  variance_type: fixed_small
train:
  epochs: 51  # reference: --max_epoch 50 looped as range(51)
  batch_size: 1  # reference; fdtools: 8
  lr: 1.0e-4
  window_frames: null  # reference: whole sequences; fdtools: 150-frame random windows
  windows_per_take: one  # reference: one pass over each sequence per epoch
  loss: huber
  amp: "off"  # reference: fp32; fdtools: fp16 autocast on CUDA
  subject_order: listed  # reference: one-hot in the listed order F2 F3 F4 M3 M4 M5; fdtools: sorted
  val_unseen_conditions: all  # reference: unseen subjects under every condition; fdtools: one
  val_timesteps: 4  # reference: one random t per file (noisy); fdtools: fixed timesteps
  seed: 0
sample:
  scheduler: ddpm  # reference: ancestral DDPM over every step
  steps: null
  seed: 0
  checkpoint: last  # reference: the last epoch; fdtools: best
  frame_count: reference  # reference predict.py: int(N / 16000 * fps) - 1; fdtools: duration
  condition_noise: per_condition  # reference: fresh noise for every Test-B condition; fdtools: shared
