"""The FaceDiffuser denoiser (one code path for vertex and rig data) and its configuration."""

from fdtools.model.config import ModelConfig

__all__ = ["FaceDiffuser", "ModelConfig", "build_model"]


def __getattr__(name: str):  # torch is imported only when the model itself is needed
    if name == "FaceDiffuser":
        from fdtools.model.facediffuser import FaceDiffuser

        return FaceDiffuser
    if name == "build_model":
        from fdtools.model.facediffuser import build_model

        return build_model
    raise AttributeError(name)
