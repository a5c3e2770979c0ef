# V-FaceDiffuser on Multiface (MeshTalk 6172-vertex topology, 30 fps), paper-exact where it changes
# results (reference code e15f350). fdtools' choices: multiface-fast.yaml. Record: docs/fidelity.md.
# The meshtalk_6172 topology needs `--option meshtalk_template=.../face_template.obj` (or meshtalk_indices).
version: 1
name: multiface
description: V-FaceDiffuser on Multiface, FaceDiffuser split (9 seen subjects; test_a seen, test_b unseen), global min-max [-1, 1] as the reference.
dataset: multiface
# reference: per-axis global min-max scaling of the mm coordinates to [-1, 1] at preprocessing
ingest: {format: multiface, options: {topology: meshtalk_6172, normalize: facediffuser_minmax}}
split: {scheme: multiface, train: train, val: val, test: test_a}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}  # reference: SpecAugment on while fine-tuning
  cache: true
model:
  feature_dim: 256
  audio_path: project
  gru_dim: 256
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  timestep_embedding: onehot  # reference; fdtools: sinusoidal
  style: onehot
  target: absolute  # reference; fdtools: displacement
  normalize: none  # reference (the data are already in [-1, 1]); fdtools: standardize
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 51  # reference: range(max_epoch + 1)
  batch_size: 1  # reference; fdtools: 8
  lr: 1.0e-4
  window_frames: null  # reference: whole sequences; fdtools: 180-frame windows
  windows_per_take: one
  amp: "off"  # reference: fp32
  subject_order: listed  # reference: one-hot over ids 2 3 6 7 9 10 11 12 13 in that order; fdtools: sorted names
  val_unseen_conditions: all
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0, checkpoint: last, frame_count: reference, condition_noise: per_condition}  # reference: last epoch, int(N/16000*fps) - 1 frames, fresh noise per condition
