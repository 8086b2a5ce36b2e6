"""Strict YAML reading for every file users write (manifests, pipelines, configs, hand specs).

PyYAML silently keeps the last of two equal keys; a duplicated key in a manifest is almost
always a mistake (two ``mug:`` lines), so this loader rejects it. PyYAML also follows YAML 1.1,
where ``1e-6`` (an exponent without a dot) is a string; this loader reads it as the float it is in
YAML 1.2, everywhere (a config field, a free-form mapping, a ``--set`` value).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from graspforge.core.errors import InvalidInputError


class _StrictLoader(yaml.SafeLoader):
    """A safe loader that refuses duplicate mapping keys and reads YAML 1.2 exponent floats."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    out: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2's exponent floats that YAML 1.1 leaves as strings: 1e-6, 2E5, +3e2, .5e-3 (1.0e-6 already is one)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_yaml(text: str, source: Path | str) -> Any:
    """Parse YAML text; malformed YAML or duplicate keys raise one line naming ``source`` and the line."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise InvalidInputError(f"{source}: malformed YAML{at}: {problem}") from None


def parse_value(text: str) -> Any:
    """One YAML scalar or flow value (a ``--set`` value) read as the files are; malformed YAML: the text itself."""
    try:
        return parse_yaml(text, "--set")
    except InvalidInputError:
        return text


def read_yaml(path: Path) -> Any:
    """Read and parse a YAML file (unreadable file, malformed YAML, duplicate keys: one-line errors)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise InvalidInputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return parse_yaml(text, path)

