# One FaceDiffuser trunk trained on a vertex and a rig dataset at once (fdtools.train.joint): the demo
# store's synthetic BIWI (500-vertex mesh, 25 fps) and BEAT (ARKit 51, trained at 30 fps; both k = 2
# audio frames per motion frame). Shared: log-mel audio path, timestep embedding, GRU, subject style
# over the union of (dataset, subject). Per head: x_t encoder, output layer, normalisation from its
# own training split, windows. Batches draw each slot's dataset by `weight`, so they mix datasets.
#   fdtools demo --no-train                      # or the recipes in biwi-demo.yaml / beat-demo.yaml
#   fdtools train demo/store.zarr --pipeline joint-demo --out runs/joint
#   fdtools sample runs/joint --head beat --audio speech.wav --out anim.zarr     # or --all-heads
version: 1
name: joint-demo
description: Joint V/B-FaceDiffuser, one trunk with BIWI (vertex) and BEAT (rig) heads, offline log-mel encoder, CPU-sized.
split: {scheme: random, train: train, val: val, test: test, params: {by: sequence}}
audio: {encoder: logmel, options: {dim: 64}, cache: true}
model:
  feature_dim: 64
  gru_dim: 128
  gru_layers: 2
  dropout: 0.1
  timestep_embedding: sinusoidal
  style: onehot
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 100, beta_schedule: cosine, prediction_type: sample}
train:
  epochs: 50
  batch_size: 16
  lr: 1.0e-3
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddim, steps: 20, eta: 0.0, seed: 0}
heads:
  biwi:
    dataset: biwi
    weight: 1.0
    synth: {format: biwi, options: {subjects: 3, sentences: 10, seconds: 4.0, vertices: 500, seed: 0}}
    ingest: {format: biwi, options: {vertices: 500, normalize: codetalker}}
    model: {noise_encoder: conv_pool, target: displacement}
    train: {window_frames: 75}
  beat:
    dataset: beat
    weight: 1.0
    synth: {format: beat, options: {subjects: 2, sentences: 12, seconds: 8.0, seed: 0}}
    ingest: {format: beat, options: {}}
    model: {noise_encoder: linear, target: absolute}
    train: {window_frames: 90, motion_fps: 30}
