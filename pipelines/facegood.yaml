# B-FaceDiffuser on real speech: FACEGOOD-Audio2Face's five released takes (116 rig controls at 30 fps,
# Mandarin speech, animator-made curves). Trains in 21-24 min on one thread of a busy 2-core machine.
#   fdtools ingest facegood FACEGOOD/code/train --out STORE
#   fdtools split STORE --scheme take-holdout                  # test: the last take; val: last 10 s of the others
#   fdtools train STORE --pipeline facegood --out RUN
#   fdtools evaluate RUN --store STORE --out REPORT
# The bundled starter model (fdtools models) is this pipeline trained with `-p test_takes=none`.
#
# Chosen by measurement on a held-out take: train on takes 01-03, score take 04 (take 05 never looked
# at: benchmarks/bench_real.py --test-take 1114_2_04 --exclude 1114_2_05, DDIM 20, one sample), per-frame
# L2 over the 116 controls / jaw r:
#   400 steps 0.169 / 0.838; 1600 steps 0.159 / 0.823 (kept: lowest L2); feature 128 + GRU 256 at
#   800 steps 0.173 / 0.832; dropout 0.3 at 1000 steps 0.173 / 0.838; 300-frame windows 0.179 / 0.825.
# Remeasured 2026-12-23 at 300 epochs (1200 steps on three takes, one thread): Huber loss 0.165 / 0.817;
#   L1 loss 0.154 / 0.823 (kept); a head dilated by 2 (audio.options.dilation=2, +-0.56 s of audio)
#   0.161 / 0.824 with Huber, 0.169 / 0.788 with L1.
# Differences from the paper's BEAT settings (beat.yaml), and why:
version: 1
name: facegood
description: B-FaceDiffuser on FACEGOOD-Audio2Face (116 rig controls, 30 fps, real Mandarin speech), offline log-mel encoder, take-level hold-out; trains on 2 CPU cores.
dataset: facegood
ingest: {format: facegood, options: {}}
# paper: BEAT clips split at clip level; here whole takes are held out (5 takes), validation on their tails
split: {scheme: take-holdout, train: train, val: val, test: test, params: {test_takes: [last], val_seconds: 10}}
# paper: HuBERT-base; no pretrained weights are available offline, so the log-mel encoder. Its head has
# 3 convolutions of width 9 at 50 Hz (+-240 ms of audio around each frame): the GRU is causal, so the
# encoder is what sees the audio ahead of a frame
audio: {encoder: logmel, options: {n_mels: 80, dim: 64, kernel_size: 9, layers: 3}, cache: true}
model:
  feature_dim: 64  # paper 256: 9.3 min of data; the wider model scored worse on the held-out take (above)
  audio_path: project  # paper: raw features into the GRU
  gru_dim: 128  # paper 256 (as feature_dim)
  gru_layers: 2
  dropout: 0.1  # paper 0.3: 0.3 scored worse on the held-out take (above)
  noise_encoder: linear  # paper: raw x_t (not measured here; the fdtools rig default in joint runs)
  timestep_embedding: sinusoidal  # paper: one-hot over 1000 steps
  fusion_norm: true
  style: none  # one rig, one voice
  target: absolute
  normalize: standardize  # paper: none; the controls' ranges differ (most rest at 0)
  output_init: zero  # the model starts at the training mean pose
# paper: 1000 steps; 100 keep full DDPM sampling of a 2-minute take to a few minutes on a CPU
diffusion: {num_train_timesteps: 100, beta_schedule: cosine, prediction_type: sample, variance_type: fixed_small}
train:
  epochs: 300  # 1800 steps of 16 windows on four takes, 2100 on five (paper: 100 epochs of whole clips, batch 1)
  batch_size: 16  # paper 1
  lr: 1.0e-3  # paper 1e-4
  # paper: Huber (delta 1), near MSE on standardised controls, which pulls toward the conditional mean;
  # L1 pulls toward the median, and most controls rest at 0 between movements (0.154 against 0.165, above)
  loss: l1
  window_frames: 150  # paper: each 10 s clip whole; 5 s windows of 2-minute takes
  motion_fps: 30
  val_timesteps: 4
  seed: 0
# paper: DDPM over every step (--sampler ddpm gives the full chain). DDIM 2 by measurement (the L1 model
# trained on takes 01-03, take 04, seeds 0 / 1, L2 / jaw r): DDIM 1 0.149 0.147 / 0.813 0.814 (the jaw
# too flat); DDIM 2 0.147 0.148 / 0.835 0.832 (kept); DDIM 5 0.151 0.152 / 0.826 0.823; DDIM 20 0.154
# 0.155 / 0.823 0.820. The fewer the steps, the closer a sample is to the mean given the audio.
sample: {scheduler: ddim, steps: 2, eta: 0.0, seed: 0, checkpoint: last, frame_count: duration}
