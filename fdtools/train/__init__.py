"""Training: ``TrainConfig``, the windowed store dataset, the loop, checkpoints and DDP helpers.

``TrainConfig`` (torch-free) lives in :mod:`fdtools.pipeline.train_config`; import ``fdtools.train.loop`` for :func:`train`.
"""

from fdtools.pipeline.train_config import TrainConfig

__all__ = ["TrainConfig", "train"]


def __getattr__(name: str):
    if name == "train":
        from fdtools.train.loop import train

        return train
    raise AttributeError(name)
