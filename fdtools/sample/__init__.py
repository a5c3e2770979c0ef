"""Sampling animation from a trained run (``load_run``, ``generate``)."""

__all__ = ["Run", "generate", "load_run"]


def __getattr__(name: str):  # torch loads only when sampling is used
    if name in __all__:
        from fdtools.sample import sampler

        return getattr(sampler, name)
    raise AttributeError(name)
