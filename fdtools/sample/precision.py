"""``precision: auto``: bf16 autocast only where this machine measures it faster than float32.

bf16 matrix products are fast on CPUs with AMX or AVX-512 BF16 and on GPUs, and several times
*slower* than float32 on CPUs that emulate them. ``auto`` times a few products shaped like the
denoiser's and the speech encoder's (float32 vs bf16 autocast) once per machine, torch version,
device and thread count, caches the result in ``$XDG_CACHE_HOME/fdtools/precision.json``
(``FDTOOLS_CACHE_DIR`` overrides the folder), and picks bf16 only when it was at least
:data:`MIN_SPEEDUP` times faster.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import torch

MIN_SPEEDUP = 1.2  # bf16 must be clearly faster: it also costs accuracy
CACHE_VERSION = 1
# (rows, in, out): the decoder's GRU-width products and the encoder's 768 -> 3072 feed-forward
SHAPES = ((256, 512, 1536), (200, 768, 3072))


def _cpu_signature() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        import platform

        return platform.processor() or platform.machine()
    model = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")), "")
    flags = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("flags")), "")
    return f"{model} {hashlib.sha256(flags.encode()).hexdigest()[:12]}"


def machine_key(device: torch.device) -> str:
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else _cpu_signature()
    return f"v{CACHE_VERSION}|{device.type}|{where}|torch {torch.__version__}|threads {torch.get_num_threads()}"


def cache_file() -> Path:
    folder = os.environ.get("FDTOOLS_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fdtools"
    return Path(folder) / "precision.json"


def _time_products(device: torch.device, bf16: bool, repeats: int = 5) -> float:
    gen = torch.Generator().manual_seed(0)
    layers = [(torch.randn(rows, d_in, generator=gen).to(device), torch.nn.Linear(d_in, d_out).to(device)) for rows, d_in, d_out in SHAPES]
    best = float("inf")
    with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
        for r in range(repeats + 1):
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            started = time.perf_counter()
            for x, layer in layers:
                layer(x)
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            if r:  # the first round warms up
                best = min(best, time.perf_counter() - started)
    return best


def measure(device: torch.device) -> dict:
    fp32, bf16 = _time_products(device, False), _time_products(device, True)
    return {"fp32_s": fp32, "bf16_s": bf16, "choice": "bf16" if bf16 * MIN_SPEEDUP <= fp32 else "fp32"}


def auto_precision(device: torch.device) -> str:
    """"bf16" or "fp32" for ``device``: the cached measurement of this machine, measured on first use."""
    key, path = machine_key(device), cache_file()
    try:
        cache = json.loads(path.read_text())
    except (OSError, ValueError):
        cache = {}
    entry = cache.get(key) if isinstance(cache, dict) else None
    if not isinstance(entry, dict) or entry.get("choice") not in ("fp32", "bf16"):
        entry = measure(device)
        cache = {**(cache if isinstance(cache, dict) else {}), key: entry}
        try:  # a read-only home only costs the measurement next time
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(cache, indent=1) + "\n")
            os.replace(tmp, path)
        except OSError:
            pass
    return entry["choice"]
