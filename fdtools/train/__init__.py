"""Training: ``TrainConfig``, the windowed store dataset, the loop, checkpoints and DDP helpers.

``fdtools.train.config`` is torch-free; import ``fdtools.train.loop`` for :func:`train`.
"""

from fdtools.train.config import TrainConfig

__all__ = ["TrainConfig", "train"]


def __getattr__(name: str):
    if name == "train":
        from fdtools.train.loop import train

        return train
    raise AttributeError(name)
