"""``fdtools train --init RUN``: start a new model's trunk from a trained (joint) run.

The trunk (audio encoder head, audio projection, timestep embedding, fusion norm, GRU; see
:data:`fdtools.model.joint.TRUNK_MODULES`) is copied from RUN; a head's own layers (x_t encoder,
output, normalisation) and the subject style start fresh, since the new dataset has its own channels
and subjects. So a new dataset (a new rig) is fine-tuned from a trunk that already maps speech to
motion.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from fdtools.errors import ConfigError
from fdtools.model.joint import TRUNK_MODULES
from fdtools.train.checkpoint import find_checkpoint, load_checkpoint


def trunk_state(run_dir: str | Path, checkpoint: str = "best") -> tuple[dict[str, torch.Tensor], Path]:
    """RUN's trunk parameters, keyed as in a single-dataset FaceDiffuser (``gru.weight_ih_l0``, ...)."""
    path = find_checkpoint(run_dir, checkpoint)
    ckpt = load_checkpoint(path)
    state = ckpt["model"]
    if "joint" in ckpt:  # every head holds the same trunk: take the first head's copy
        prefix = f"{next(iter(ckpt['joint']['heads']))}."
        state = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
    return {k: v for k, v in state.items() if k.split(".")[0] in TRUNK_MODULES}, path


def init_trunk(model: nn.Module, run_dir: str | Path, checkpoint: str = "best") -> dict[str, Any]:
    """Copy RUN's trunk into ``model`` (a FaceDiffuser or a JointFaceDiffuser) in place; returns what was copied."""
    from fdtools.model.joint import JointFaceDiffuser

    state, path = trunk_state(run_dir, checkpoint)
    target = model.trunk if isinstance(model, JointFaceDiffuser) else model
    own = target.state_dict()
    # a fully frozen pretrained encoder is not in checkpoints (it is reloaded from its source)
    wanted = {k: v for k, v in own.items() if k.split(".")[0] in TRUNK_MODULES and not (k.startswith("audio_encoder.backbone.") and k not in state)}
    missing = sorted(set(wanted) - set(state))
    mismatched = [k for k in wanted if k in state and tuple(state[k].shape) != tuple(wanted[k].shape)]
    if missing or mismatched:
        detail = ", ".join(f"{k} {tuple(state[k].shape)} vs {tuple(wanted[k].shape)}" for k in mismatched[:3]) or ", ".join(missing[:3])
        raise ConfigError(f"--init {path}: its trunk does not fit this model ({detail}); use the same model.feature_dim, gru_dim, "
                          "gru_layers, audio encoder and an x_t projection (model.noise_encoder linear/mlp/conv_pool, not none)")
    with torch.no_grad():
        for key in wanted:
            own[key].copy_(state[key])
    return {"init": str(path), "tensors": len(wanted)}
