"""The one typed way to read what users write: plain dataclasses, built strictly from YAML data.

``load_yaml_as(cls, path)`` reads a YAML file into dataclass ``cls`` (stage configs, pipeline
files, hand specs); ``config_from_dict`` does the same for data already parsed. Unknown keys,
missing required keys and wrong types are one-line ``InvalidInputError``s (exit 3) naming the
file and the key, e.g. ``pipelines/x.yaml: steps[1].inputs: expected a mapping, got list``.
Configs are saved back as dicts (``config_to_dict``) in artifact manifests.

A config field may carry ``metadata={"identity": False}`` when it does not change the
artifact's content (a path whose file content is hashed separately, a worker count); such
fields are recorded in the manifest but left out of the artifact id.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from graspforge.core.errors import InvalidInputError
from graspforge.core.yamlio import parse_value, read_yaml

C = TypeVar("C")


def config_to_dict(config: Any) -> dict[str, Any]:
    """The fully resolved config as JSON-able data (enums as values, paths as strings)."""

    def convert(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return {f.name: convert(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, enum.Enum):
            return value.value
        if isinstance(value, Path):
            return str(value)
        if isinstance(value, (list, tuple)):
            return [convert(v) for v in value]
        if isinstance(value, dict):
            return {str(k): convert(v) for k, v in value.items()}
        return value

    return convert(config)


def identity_dict(config: Any) -> dict[str, Any]:
    """The config fields that define the artifact's content (those not marked identity=False)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        if f.metadata.get("identity", True) is False:
            continue
        value = getattr(config, f.name)
        out[f.name] = identity_dict(value) if dataclasses.is_dataclass(value) else config_to_dict(value)
    return out


def _at(where: str, problem: str) -> str:
    """``where: problem`` (``where`` may end in ":" already, as a file name does)."""
    return f"{where} {problem}" if where.endswith(":") else f"{where}: {problem}"


def _key(where: str, key: str) -> str:
    """The location of ``key`` inside ``where``."""
    return f"{where} {key}" if where.endswith(":") else f"{where}.{key}"


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    """``value`` (parsed YAML) checked against and converted to type ``annotation``; one-line errors."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(value, args, where)
    if origin is typing.Literal:
        if value not in args:
            raise InvalidInputError(_at(where, f"{value!r} is not one of {', '.join(map(repr, args))}"))
        return value
    if origin in (list, tuple):
        return _coerce_sequence(value, origin, args, where)
    if origin is dict:
        if not isinstance(value, dict):
            raise InvalidInputError(_at(where, f"expected a mapping, got {type(value).__name__}"))
        vt = args[1] if len(args) == 2 else Any
        return {str(k): _coerce(v, vt, _key(where, str(k))) for k, v in value.items()}
    if dataclasses.is_dataclass(annotation):
        if isinstance(value, annotation):
            return value
        return config_from_dict(annotation, value, where)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        try:
            return annotation(value)
        except ValueError:
            choices = ", ".join(repr(m.value) for m in annotation)
            raise InvalidInputError(_at(where, f"{value!r} is not one of {choices}")) from None
    return _coerce_scalar(value, annotation, where)


def _coerce_union(value: Any, args: tuple[Any, ...], where: str) -> Any:
    """``value`` as the first of the union's members ``args`` it fits (None if allowed and given)."""
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in args:
        if arg is type(None):
            continue
        try:
            return _coerce(value, arg, where)
        except InvalidInputError as exc:
            errors.append(str(exc))
    raise InvalidInputError(errors[0] if errors else _at(where, f"invalid value {value!r}"))


def _coerce_sequence(value: Any, origin: type, args: tuple[Any, ...], where: str) -> list[Any] | tuple[Any, ...]:
    """``value`` as ``list[args[0]]``, ``tuple[args[0], ...]`` or the fixed-length ``tuple[*args]``."""
    if not isinstance(value, (list, tuple)):
        raise InvalidInputError(_at(where, f"expected a list, got {type(value).__name__}"))
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise InvalidInputError(_at(where, f"expected {len(args)} values, got {len(value)}"))
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    item = args[0] if args else Any
    seq = [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    return tuple(seq) if origin is tuple else seq


def _coerce_scalar(value: Any, annotation: Any, where: str) -> Any:
    """``value`` as a bool, int, float (an int is accepted), str or Path; any other type passes as is."""
    if annotation is bool:
        if not isinstance(value, bool):
            raise InvalidInputError(_at(where, f"expected true/false, got {value!r}"))
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidInputError(_at(where, f"expected an integer, got {value!r}"))
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidInputError(_at(where, f"expected a number, got {value!r}"))
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise InvalidInputError(_at(where, f"expected a string, got {value!r}"))
        return value
    if annotation is Path:
        if not isinstance(value, (str, Path)):
            raise InvalidInputError(_at(where, f"expected a path, got {value!r}"))
        return Path(value)
    return value


def config_from_dict(cls: type[C], data: Any, where: str = "config") -> C:
    """Build dataclass ``cls`` from ``data``, rejecting unknown keys and wrong types (one-line errors)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InvalidInputError(_at(where, f"expected a mapping, got {type(data).__name__}"))
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(map(str, data)) - set(fields))
    if unknown:
        raise InvalidInputError(_at(where, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(fields))})"))
    for name, f in fields.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.init and name not in data:
            raise InvalidInputError(_at(where, f"missing required key {name!r}"))
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(value, hints[name], _key(where, name))
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:  # __post_init__ validation
        raise InvalidInputError(_at(where, str(exc))) from None


def load_yaml_as(cls: type[C], path: Path) -> C:
    """Read the YAML file ``path`` into dataclass ``cls`` (errors: one line naming the file and the key)."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise InvalidInputError(f"{path}: expected a mapping, got {type(data).__name__}")
    return config_from_dict(cls, data, f"{path}:")


def apply_overrides(data: dict[str, Any], overrides: list[str], where: str = "--set") -> dict[str, Any]:
    """Apply ``key.sub=value`` overrides (values parsed as YAML, as the config files are) to a nested dict."""
    out = dict(data)
    for item in overrides:
        if "=" not in item:
            raise InvalidInputError(f"{where} {item!r}: expected KEY=VALUE")
        key, raw = item.split("=", 1)
        value = parse_value(raw)
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            child = dict(child) if isinstance(child, dict) else {}
            node[part] = child
            node = child
        node[parts[-1]] = value
    return out
