"""Parse JSON and YAML documents with bounded size, depth, expansion and integers.

Every JSON or YAML file fdtools reads (store metadata, pipelines, split files, retarget maps, glTF
JSON, model configs) goes through :func:`parse_json` or :func:`parse_yaml`, so a small hostile file
cannot make a reader recurse without end, expand YAML aliases into a billion nodes ("billion laughs")
or carry an integer of hundreds of digits into float arithmetic. A document over a bound is refused
with :class:`fdtools.errors.FormatError` naming the file and the bound, before it is built.
"""

from __future__ import annotations

import json
from typing import Any

from fdtools.errors import FormatError

MAX_DOCUMENT_BYTES = 256 * 2**20
MAX_DEPTH = 100
# YAML nodes after alias expansion: a 1 KB file of nested aliases names 10^9 of them
MAX_EXPANDED_NODES = 2_000_000
MAX_INT_DIGITS = 30  # ample for any count, index or seed; 10**400 is not a number fdtools means


def _int(text: str) -> int:
    if len(text.lstrip("+-")) > MAX_INT_DIGITS:
        raise ValueError(f"integer of {len(text.lstrip('+-'))} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def check_depth(source: object, value: Any) -> None:
    """FormatError when ``value`` nests lists/dicts deeper than :data:`MAX_DEPTH` (walked without recursion)."""
    stack = [(value, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > MAX_DEPTH:
                raise FormatError(source, f"nested deeper than {MAX_DEPTH} levels")
            stack.extend((child, depth + 1) for child in (node.values() if isinstance(node, dict) else node))


def parse_json(text: str | bytes, source: object, **kwargs: Any) -> Any:
    """``json.loads`` within the bounds of this module; FormatError naming ``source`` otherwise."""
    if len(text) > MAX_DOCUMENT_BYTES:
        raise FormatError(source, f"{len(text)} bytes of JSON (at most {MAX_DOCUMENT_BYTES})")
    try:
        value = json.loads(text, parse_int=_int, **kwargs)
    except RecursionError:
        raise FormatError(source, f"JSON nested deeper than {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as err:
        raise FormatError(source, f"not valid JSON at line {err.lineno} column {err.colno}: {err.msg}") from None
    except (ValueError, UnicodeDecodeError) as err:
        raise FormatError(source, f"not valid JSON: {err}") from None
    check_depth(source, value)
    return value


def _bounded_loader(base: type) -> type:
    import yaml

    class BoundedLoader(base):  # type: ignore[misc, valid-type]
        """A SafeLoader that checks the composed node graph before building any Python object."""

        _depth = 0

        def compose_node(self, parent, index):  # noqa: ANN001, ANN201 - yaml's API; refuses depth as it composes
            self._depth += 1
            try:
                if self._depth > MAX_DEPTH:
                    raise FormatError(self.name, f"YAML nested deeper than {MAX_DEPTH} levels")
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

        def get_single_node(self):  # noqa: ANN201 - yaml's API
            node = super().get_single_node()
            if node is not None:
                _check_nodes(self.name, node)
            return node

        def construct_yaml_int(self, node):  # noqa: ANN001, ANN201
            digits = str(node.value).replace("_", "").lstrip("+-")
            if len(digits) > MAX_INT_DIGITS:
                raise yaml.constructor.ConstructorError(None, None, f"integer of {len(digits)} digits (at most {MAX_INT_DIGITS})", node.start_mark)
            return super().construct_yaml_int(node)

    BoundedLoader.add_constructor("tag:yaml.org,2002:int", BoundedLoader.construct_yaml_int)
    return BoundedLoader


def _check_nodes(source: object, root: Any) -> None:
    """Refuse a node graph that nests too deep or expands (aliases followed) to too many nodes.

    Aliases share nodes, so sizes are memoised per node: the walk is linear in the file's size while
    it computes the size of the expanded document."""
    import yaml

    sizes: dict[int, int] = {}
    stack: list[tuple[Any, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, children_done = stack.pop()
        if depth > MAX_DEPTH:
            raise FormatError(source, f"YAML nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        if id(node) in sizes:
            continue
        if children_done or not children:
            sizes[id(node)] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[id(node)] > MAX_EXPANDED_NODES:
                raise FormatError(source, f"YAML expands (aliases followed) to over {MAX_EXPANDED_NODES} nodes")
            continue
        stack.append((node, depth, True))
        stack.extend((c, depth + 1, False) for c in children if id(c) not in sizes)


def _flow_depth(text: str) -> int:
    """The deepest nesting of ``[``/``{`` in ``text``, brackets counted as written (also inside quotes:
    an over-estimate only for text holding over :data:`MAX_DEPTH` unclosed brackets in strings)."""
    import numpy as np

    codes = np.frombuffer(text.encode("utf-8", "replace"), np.uint8)
    if not codes.size:
        return 0
    step = np.isin(codes, (0x5B, 0x7B)).astype(np.int32) - np.isin(codes, (0x5D, 0x7D)).astype(np.int32)
    return int(np.cumsum(step).max())


_LOADERS: dict[type, type] = {}


def parse_yaml(text: str, source: object, loader: type | None = None) -> Any:
    """``yaml.load`` with a SafeLoader (``loader``, a SafeLoader subclass, or SafeLoader itself) within
    the bounds of this module; FormatError naming ``source`` otherwise."""
    import yaml

    if len(text) > MAX_DOCUMENT_BYTES:
        raise FormatError(source, f"{len(text)} bytes of YAML (at most {MAX_DOCUMENT_BYTES})")
    if _flow_depth(text) > MAX_DEPTH:  # PyYAML's scanner is quadratic in flow nesting: refuse before it runs
        raise FormatError(source, f"YAML nested deeper than {MAX_DEPTH} levels")
    base = loader or yaml.SafeLoader
    if not issubclass(base, yaml.SafeLoader):
        raise TypeError("parse_yaml takes SafeLoader subclasses only")
    bounded = _LOADERS.setdefault(base, _bounded_loader(base))
    reader = bounded(text)
    reader.name = str(source)
    try:
        return reader.get_single_data()
    except RecursionError:
        raise FormatError(source, f"YAML nested deeper than {MAX_DEPTH} levels") from None
    except yaml.YAMLError as err:
        raise FormatError(source, f"not valid YAML: {err}".replace("\n", " ")) from None
    finally:
        reader.dispose()
