# V-FaceDiffuser on a small synthetic BIWI set on the BIWI face decimated to 680 vertices (the procedural
# face of that size without the shared data folder); minutes on 2 CPU cores.
#   fdtools synth biwi SRC --subjects 3 --sentences 10 --seconds 4 --vertices 680
#   fdtools ingest biwi SRC --out STORE --vertices 680 --normalize codetalker --regions SRC/regions
#   fdtools split STORE --scheme random --by sequence
#   fdtools train STORE --pipeline biwi-demo --out RUN
version: 1
name: biwi-demo
description: V-FaceDiffuser, offline log-mel encoder, synthetic BIWI on a decimated real face, CPU-sized.
dataset: biwi
synth: {format: biwi, options: {subjects: 3, sentences: 10, seconds: 4.0, vertices: 680, seed: 0}}
ingest: {format: biwi, options: {vertices: 680, normalize: codetalker}}
split: {scheme: random, train: train, val: val, test: test, params: {by: sequence}}
audio: {encoder: logmel, options: {dim: 64}, cache: true}
model:
  feature_dim: 64
  gru_dim: 128
  gru_layers: 2
  dropout: 0.1
  noise_encoder: conv_pool
  timestep_embedding: sinusoidal
  style: onehot
  target: displacement
  normalize: standardize
  output_init: zero
diffusion: {num_train_timesteps: 100, beta_schedule: cosine, prediction_type: sample}
train:
  epochs: 60
  batch_size: 8
  lr: 1.0e-3
  window_frames: 75
  val_timesteps: 4
  seed: 0
sample: {scheduler: ddim, steps: 20, eta: 0.0, seed: 0}
