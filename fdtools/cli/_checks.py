"""Every command-line value is checked once, here, before any command runs.

A numeric option declares its valid range with Typer's own ``min=`` and ``max=`` (both, always):

    num_samples: int = typer.Option(1, "--num-samples", "-k", min=1, max=64, help=...)

:func:`check_all_options` (run by :mod:`fdtools.cli` once every command is registered) replaces
each such range by a parser that accepts only a finite number inside it and otherwise stops with
one line naming the option and its range (``error: --max-mismatch: 'nan' is not a finite number;
give a number from 0 to 3600``), exit code 2. NaN and infinity never pass, whatever the range.
A numeric option without both bounds is a programming error: :func:`unranged_options` lists them
and the test suite fails on any. Text options refuse control characters (a newline in a
``--maya-node`` would land verbatim in the ``.anim``) and the empty string, unless the option's own
default is the empty string (then it means something, e.g. "derive the name").
"""

from __future__ import annotations

import inspect
import math
import re
import typing
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import typer
from typer.models import ArgumentInfo, OptionInfo, ParameterInfo

from fdtools.cli._common import fail

_CHECKED = "_fdtools_checked"
_ALLOW_EMPTY = "_fdtools_allow_empty"


@dataclass(frozen=True)
class CommandValue:
    """One option or argument of one command."""

    command: str  # "sample", "retarget fit" ...
    name: str  # the python parameter name
    flag: str  # "--num-samples", or the argument's name in capitals
    kind: type | None  # int, float, str, or None for other types
    info: ParameterInfo

    @property
    def is_count(self) -> bool:
        return bool(getattr(self.info, "count", False))


def iter_command_values(app: typer.Typer, prefix: str = "") -> Iterator[CommandValue]:
    """Every option and argument of every command of ``app`` (sub-apps included), with its base type."""
    callbacks: list[tuple[str, Callable[..., Any]]] = []
    if app.registered_callback is not None and app.registered_callback.callback is not None:
        callbacks.append((prefix.strip(), app.registered_callback.callback))
    for command in app.registered_commands:
        name = command.name or command.callback.__name__.replace("_", "-")
        callbacks.append((f"{prefix}{name}", command.callback))
    for command_path, callback in callbacks:
        yield from _values_of(command_path, callback)
    for group in app.registered_groups:
        sub = group.typer_instance
        name = group.name or (sub.info.name if sub is not None else "")
        if sub is not None:
            yield from iter_command_values(sub, f"{prefix}{name} ")


def _values_of(command: str, callback: Callable[..., Any]) -> Iterator[CommandValue]:
    signature = inspect.signature(callback)
    try:
        hints = typing.get_type_hints(callback)
    except Exception:  # a generated command carries its annotations in __signature__ only
        hints = {}
    for name, parameter in signature.parameters.items():
        info = parameter.default
        if not isinstance(info, (OptionInfo, ArgumentInfo)):
            continue
        annotation = hints.get(name, parameter.annotation)
        if isinstance(info, OptionInfo):
            flags = [d for d in (info.param_decls or ()) if d.startswith("--")]
            flag = flags[0].split("/")[0] if flags else "--" + name.replace("_", "-")
        else:
            flag = name.upper()
        yield CommandValue(command, name, flag, _base_type(annotation), info)


def _base_type(annotation: Any) -> type | None:
    """int / float / str behind Optional[...] or list[...]; None for anything else (bool, Path, Enum)."""
    origin = typing.get_origin(annotation)
    if origin is not None:
        inner = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _base_type(inner[0]) if len(inner) == 1 else None
    if annotation is bool:
        return None
    return annotation if annotation in (int, float, str) else None


def unranged_options(app: typer.Typer) -> list[str]:
    """Numeric options (and arguments) of ``app`` declaring no finite ``min`` and ``max``."""
    missing = []
    for value in iter_command_values(app):
        if value.kind in (int, float) and not value.is_count:
            low, high = _declared_range(value.info)
            if low is None or high is None or not (math.isfinite(low) and math.isfinite(high)):
                missing.append(f"{value.command} {value.flag}")
    return missing


def _declared_range(info: ParameterInfo) -> tuple[float | None, float | None]:
    checked = getattr(info, _CHECKED, None)
    return checked if checked is not None else (getattr(info, "min", None), getattr(info, "max", None))


def check_all_options(app: typer.Typer) -> None:
    """Install the range and text checks on every command of ``app`` (idempotent)."""
    for value in iter_command_values(app):
        info = value.info
        if getattr(info, _CHECKED, None) is not None or value.is_count or info.parser is not None:
            continue
        if value.kind in (int, float):
            low, high = _declared_range(info)
            if low is None or high is None:
                continue  # reported by unranged_options; the test suite fails on it
            setattr(info, _CHECKED, (low, high))
            info.min = info.max = None  # the parser below checks the range, with a one-line message
            info.parser = number_parser(value.flag, value.kind, low, high)
            info.metavar = info.metavar or ("INTEGER" if value.kind is int else "FLOAT")
            if info.help and "Range:" not in info.help:
                info.help = f"{info.help.rstrip().rstrip('.')}. Range: {_show(low)} to {_show(high)}."
        elif value.kind is str:
            setattr(info, _CHECKED, (None, None))
            if value.flag == "--device":
                info.parser = device_parser(value.flag)
            else:
                # an option whose own default is empty means something by it (e.g. "derive the name")
                empty_ok = info.default == ""
                setattr(info, _ALLOW_EMPTY, empty_ok)  # read back by the option tests
                info.parser = text_parser(value.flag, empty_ok)
            info.metavar = info.metavar or "TEXT"


def number_parser(flag: str, kind: type, low: float, high: float) -> Callable[[Any], Any]:
    """A Typer parser: text -> a finite ``kind`` in [low, high], or a one-line error and exit 2."""
    noun = "a whole number" if kind is int else "a number"
    wanted = f"give {noun} from {_show(low)} to {_show(high)}"

    def parse(text: Any) -> Any:
        if not isinstance(text, str):  # a default, already a number
            return text
        try:
            number = float(text.strip())
        except ValueError:
            fail(f"{flag}: {text!r} is not {noun}; {wanted}", code=2)
        if not math.isfinite(number):
            fail(f"{flag}: {text!r} is not a finite number; {wanted}", code=2)
        if kind is int:
            if number != int(number):
                fail(f"{flag}: {text!r} is not {noun}; {wanted}", code=2)
            number = int(text.strip()) if text.strip().lstrip("+-").isdigit() else int(number)
        if not low <= number <= high:
            fail(f"{flag}: {text.strip()} is out of range; {wanted}", code=2)
        return number

    return parse


def text_parser(flag: str, empty_ok: bool) -> Callable[[Any], Any]:
    """A Typer parser for text values: no control characters, and not empty unless ``empty_ok``."""

    def parse(text: Any) -> Any:
        if not isinstance(text, str):
            return text
        if not empty_ok and not text.strip():
            fail(f"{flag}: the value is empty", code=2)
        bad = next((c for c in text if ord(c) < 32 or ord(c) == 127), None)
        if bad is not None:
            fail(f"{flag}: the value contains the control character {bad!r} (one line of text expected)", code=2)
        return text

    return parse


_DEVICE = re.compile(r"^(cpu|mps|cuda(:\d{1,2})?)$")


def device_parser(flag: str) -> Callable[[Any], Any]:
    """A Typer parser for ``--device``: cpu, cuda, cuda:N or mps, and only one this machine has."""

    def parse(text: Any) -> Any:
        if not isinstance(text, str):
            return text
        name = text.strip().lower()
        if not _DEVICE.match(name):
            fail(f"{flag}: {text!r} is not a device; give cpu, cuda, cuda:N or mps", code=2)
        if name == "cpu":
            return name
        import torch

        if name == "mps":
            if not (getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()):
                fail(f"{flag}: mps is not available on this machine; give cpu", code=2)
            return name
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(name.partition(":")[2] or 0)
        if index >= count:
            found = f"{count} CUDA device(s), cuda:0 to cuda:{count - 1}" if count else "no CUDA device"
            fail(f"{flag}: {name} is not available on this machine (torch finds {found}); give cpu", code=2)
        return name

    return parse


def _show(bound: float) -> str:
    if isinstance(bound, float) and bound.is_integer() and abs(bound) < 1e15:
        return str(int(bound))
    return f"{bound:g}"
