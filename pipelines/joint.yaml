# One FaceDiffuser trunk over BIWI + VOCASET (vertex meshes) and BEAT + UUDaMM (rigs), from one store
# holding the four datasets (fdtools ingest each into the same STORE, then fdtools split each with the
# scheme named below). fdtools' own choices (see the *-fast pipelines), not a paper reproduction: no
# paper trains one model across datasets. Every head trains at a frame rate with k = 2 HuBERT frames
# per motion frame (BIWI 25 fps, the others 30 fps), so the audio path is shared.
# Shared: HuBERT (paper freeze), audio projection, timestep embedding, fusion norm, 3-layer 512-wide GRU,
# subject style over the union of (dataset, subject). Per head: x_t encoder, output, normalisation.
#   fdtools train STORE --pipeline joint --out runs/joint
#   fdtools sample runs/joint --all-heads --audio speech.wav --out anim.zarr
version: 1
name: joint
description: Joint V/B-FaceDiffuser, one trunk with BIWI, VOCASET, BEAT and UUDaMM heads, HuBERT, fdtools defaults.
split: {scheme: random, train: train, val: val, test: test, params: {by: take, ratios: [0.8, 0.1, 0.1]}}
audio:
  encoder: hubert:facebook/hubert-base-ls960
  options: {freeze: paper, spec_augment: false}
  cache: true
model:
  feature_dim: 512
  audio_path: project
  gru_dim: 512
  gru_layers: 3
  dropout: 0.3
  timestep_embedding: sinusoidal
  fusion_norm: true
  style: onehot
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 1000, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 50
  batch_size: 16
  lr: 1.0e-4
  loss: huber
  amp: auto
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddpm, steps: null, seed: 0, checkpoint: best, frame_count: duration}
heads:
  biwi:
    weight: 1.0
    ingest: {format: biwi, options: {normalize: codetalker}}
    split: {scheme: biwi, train: train, val: val, test: test_a}
    model: {noise_encoder: conv_pool, target: displacement}
    train: {window_frames: 150}
  vocaset:
    weight: 1.0
    ingest: {format: vocaset, options: {}}
    split: {scheme: vocaset, train: train, val: val, test: test}
    model: {noise_encoder: conv_pool, target: displacement}
    train: {window_frames: 180, motion_fps: 30}
  beat:
    weight: 1.0
    ingest: {format: beat, options: {channels: arkit51}}
    split: {scheme: beat-take, train: train, val: val, test: test, params: {speakers: [2, 4, 6, 8], types: [0]}}
    model: {noise_encoder: linear, target: absolute}
    train: {window_frames: 300, motion_fps: 30}
  uudamm:
    dataset: maya
    weight: 1.0
    ingest: {format: maya, options: {}}
    model: {noise_encoder: linear, target: absolute}
    train: {window_frames: 300}
