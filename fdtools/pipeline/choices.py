"""The one check of a pipeline value that must be one of a fixed set of names."""

from __future__ import annotations

from collections.abc import Collection

from fdtools.errors import ConfigError


def require_choice(key: str, value: object, choices: Collection[str]) -> None:
    """ConfigError ``"<key> must be one of a, b, got 'x'"`` unless ``value`` is in ``choices``."""
    if value not in choices:
        raise ConfigError(f"{key} must be one of {', '.join(choices)}, got {value!r}")
