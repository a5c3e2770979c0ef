# V-FaceDiffuser on VOCASET, paper-exact where it changes results (README / released-checkpoint
# settings: 256-d, 1000 steps, 30 fps; reference code e15f350). fdtools' choices: vocaset-fast.yaml.
# Option-by-option record: docs/fidelity.md.
version: 1
name: vocaset
description: V-FaceDiffuser on VOCASET (FLAME 5023 vertices), stored at 60 fps and trained at 30 fps, reference training and sampling.
dataset: vocaset
ingest: {format: vocaset, options: {}}
split: {scheme: vocaset, train: train, val: val, test: test}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}  # reference: SpecAugment on while fine-tuning
  cache: true
model:
  feature_dim: 256
  audio_path: project
  gru_dim: 256  # the paper says 512; 256 is what the checkpoint uses and does not overfit (FaceDiffuser#8)
  gru_layers: 2
  dropout: 0.3
  noise_encoder: conv_pool
  timestep_embedding: onehot  # reference; fdtools: sinusoidal
  style: onehot
  target: absolute  # reference; fdtools: displacement
  normalize: none  # reference; fdtools: standardize
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 51  # reference: range(max_epoch + 1)
  batch_size: 1  # reference; fdtools: 8
  lr: 1.0e-4
  window_frames: null  # reference: whole sequences; fdtools: 180-frame windows
  windows_per_take: one
  motion_fps: 30  # every second stored frame, as the reference loader does
  amp: "off"  # reference: fp32; fdtools: fp16 autocast on CUDA
  subject_order: listed  # reference: the listed FaceTalk order; fdtools: sorted
  unseen_subject: null  # with val_unseen_conditions: one, unseen subjects would use the first training subject
  val_unseen_conditions: all  # reference: val subjects are unseen and scored under every condition
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0, checkpoint: last, frame_count: reference, condition_noise: per_condition}  # reference: last epoch, int(N/16000*fps) - 1 frames, fresh noise per condition
