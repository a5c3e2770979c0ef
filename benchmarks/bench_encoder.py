"""Where rig sampling's time goes: the HuBERT-base speech encoder, per second of audio.

At BEAT size the denoiser is tiny (51 channels, 256 wide), so the encoder, run once per window, is
nearly all of sampling. This measures, in one process with the shared timing harness
(benchmarks/_timing.py: CPU seconds with one torch thread, other processes' load per block, ABBA
order of the variants), the encoder as fdtools runs it while sampling (``freeze: paper``: CNN front
end, then the transformer) on random-weight HuBERT-base:

* attention: SDPA (what fdtools loads) vs eager;
* int8 dynamic quantisation of the transformer's Linear layers (torch.ao), with its effect on the
  output: relative error of the features against float32 (random weights: a bound on the change,
  not a lip-error figure);
* window length: seconds of audio per encoder call (attention grows with the square of it).

Usage: ``python benchmarks/bench_encoder.py [--windows 2,4,10,30] [--rounds 2] [--audio 30]``.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
from pathlib import Path

import numpy as np
import torch

from _timing import abba, load_line, summarize, timed_block

HUBERT_BASE = dict(hidden_size=768, num_hidden_layers=12, num_attention_heads=12, intermediate_size=3072)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--windows", default="2,4,10,30", help="seconds of audio per encoder call")
    parser.add_argument("--audio", type=float, default=30.0, help="seconds of audio encoded per block")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--max-others", type=float, default=0.25)
    args = parser.parse_args()
    torch.set_num_threads(1)
    import transformers

    from fdtools.audio.encoders import get_encoder

    with tempfile.TemporaryDirectory() as tmp:
        hub = Path(tmp) / "hubert"
        torch.manual_seed(0)
        transformers.HubertModel(transformers.HubertConfig(**HUBERT_BASE)).save_pretrained(hub)
        sdpa = get_encoder(f"hubert:{hub}", freeze="paper").eval()
        eager = get_encoder(f"hubert:{hub}", freeze="paper").eval()
        eager.backbone.config._attn_implementation = "eager"
        for layer in eager.backbone.encoder.layers:
            if hasattr(layer.attention, "config"):
                layer.attention.config._attn_implementation = "eager"
        int8 = copy.deepcopy(sdpa)
        int8.backbone.encoder = torch.ao.quantization.quantize_dynamic(int8.backbone.encoder, {torch.nn.Linear}, dtype=torch.qint8)
    variants = {"sdpa fp32": sdpa, "eager fp32": eager, "sdpa int8 linears": int8}
    rng = np.random.default_rng(0)
    audio = torch.from_numpy((0.1 * rng.standard_normal(int(args.audio * 16000))).astype(np.float32))

    def encode(encoder, window: float) -> list[torch.Tensor]:
        n = int(window * 16000)
        with torch.no_grad():
            return [encoder.forward_frozen(encoder.frontend(audio[i:i + n][None])) for i in range(0, audio.numel(), n)]

    print(f"HuBERT-base (random weights), freeze: paper (CNN + transformer), 1 torch thread, {args.audio:g} s of audio per block, "
          f"ABBA over {args.rounds} round(s); {load_line(args.max_others)}")
    for window in [float(w) for w in args.windows.split(",")]:
        ref = encode(sdpa, window)
        err = {k: max(float((a - b).norm() / b.norm()) for a, b in zip(encode(v, window), ref)) for k, v in variants.items()}
        blocks = []
        for name in abba(list(variants), args.rounds):
            with timed_block(name, blocks, limit=args.max_others):
                encode(variants[name], window)
        for name in variants:
            s = summarize(name, blocks)
            print(f"  window {window:4g} s  {name:18s} CPU {s.cpu_s / args.audio:.4f} s per audio s, wall {s.wall_s / args.audio:.4f} "
                  f"({s.note()}); relative error vs sdpa fp32 {err[name]:.1e}")


if __name__ == "__main__":
    main()
