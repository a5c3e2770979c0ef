# B-FaceDiffuser on UUDaMM Maya "Ray" rig controls, paper-exact where it changes results (FaceDiffDamm:
# raw 1536-d audio + sinusoidal timestep MLP + raw 192-d x_t = 2240-d GRU input at feature_dim 512, no
# LayerNorm, 4 GRU layers, N(0, 1) output init, 30 fps). fdtools' choices: uudamm-fast.yaml.
# Option-by-option record: docs/fidelity.md.
version: 1
name: uudamm
description: B-FaceDiffuser on the UUDaMM dyadic Ray-rig data (192 rig controls), reference model, training and sampling.
dataset: maya
ingest: {format: maya, options: {}}
# the reference shuffles ids 1..2537 with random.Random(1) and uses only the first 100 (a bug; the
# paper uses all 2537 per subject): a seeded take-level 80/10/10 split of all takes instead
split: {scheme: random, train: train, val: val, test: test, params: {by: take, ratios: [0.8, 0.1, 0.1]}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}  # reference: SpecAugment on while fine-tuning
  cache: true
model:
  feature_dim: 512
  audio_path: raw  # reference: raw 1536-d features into the GRU (1536 + 192 + 512 = 2240); fdtools: project
  gru_dim: 1024  # the paper; the reference code uses feature_dim (512)
  gru_layers: 4
  dropout: 0.3
  noise_encoder: none
  timestep_embedding: sinusoidal  # FaceDiffDamm also uses sinusoidal -> MLP
  fusion_norm: false  # FaceDiffDamm has no LayerNorm
  style: none
  target: absolute
  normalize: minmax  # reference: MinMaxScaler(feature_range=(-1, 1)) per channel (fitted here on the training split)
  output_init: normal  # reference: N(0, 1) weights and bias
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 100  # the paper; the reference code defaults to 50 (51 passes)
  batch_size: 1  # reference; fdtools: 8
  lr: 1.0e-4
  window_frames: 300  # the paper's ten-second sequences
  windows_per_take: one
  amp: "off"  # reference: fp32
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0, checkpoint: last, frame_count: reference}  # reference: last epoch, int(N/16000*fps) - 1 frames
evaluate: {rig_fdd: summed}  # reference blendshape script: std over time of the sum over upper channels of x^2
