"""Validate plain data (parsed TOML) into frozen dataclasses, with precise errors.

A component's config is a frozen dataclass whose fields are its constructor's arguments.
Fields may carry ``metadata`` with ``doc`` (one line), ``min``/``max`` (inclusive bounds
for numbers) and ``choices`` (allowed strings).  Supported field types: ``bool``, ``int``,
``float`` (ints accepted), ``str``, ``Literal[...]``, ``list[T]``, ``tuple[T, ...]`` and
fixed ``tuple[T, T]``, ``dict[str, T]``, nested dataclasses, and ``X | None``.

``build(cls, data, path)`` returns an instance or raises :class:`ConfigErrors` with every
problem found (key path, value, allowed values).  Unknown keys are errors.  Numbers must be
finite (NaN and infinities are refused everywhere, with the key) unless a field says
``finite=False``.  ``build_fields`` validates a partial update of some fields: the control
endpoint and the OSC input go through it, so config, control and OSC share one schema and
one set of bounds.

This is kept instead of msgspec or cattrs: those validate types, but faced also needs
every problem of a file at once, each with its key path, the value and the allowed range
in words, and the same bounds metadata feeds the config reference (faced/configdoc.py);
a library would need this layer on top of it anyway.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from faced.errors import ConfigError, ConfigErrors

_MISSING = dataclasses.MISSING


def describe(tp: Any) -> str:
    """Human description of an accepted type."""
    origin = get_origin(tp)
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (list, tuple):
        args = get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} items ({', '.join(describe(a) for a in args)})"
        return f"a list of {describe(args[0])}" if args else "a list"
    if tp is Any:
        return "any value"
    if origin is dict:
        val = get_args(tp)[1]
        return "a table (name = value)" if val is Any else f"a table of {describe(val)}"
    if origin in (Union, types.UnionType):
        parts = [describe(a) for a in get_args(tp) if a is not type(None)]
        return " or ".join(parts)
    if dataclasses.is_dataclass(tp):
        return "a table with keys " + ", ".join(f.name for f in dataclasses.fields(tp))
    return str(tp)


def _range(meta: typing.Mapping) -> str:
    lo, hi = meta.get("min"), meta.get("max")
    if lo is None and hi is None:
        return "a finite number"
    return f"a number in {lo if lo is not None else '-inf'} .. {hi if hi is not None else 'inf'}"


def _check_bounds(value: Any, meta: typing.Mapping, path: str, errors: list[ConfigError]) -> None:
    lo, hi = meta.get("min"), meta.get("max")
    if isinstance(value, float) and not math.isfinite(value) and meta.get("finite", True):
        errors.append(ConfigError(path, value, _range(meta) + " (NaN and infinities are not allowed)"))
        return
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            rng = f"{lo if lo is not None else '-inf'} .. {hi if hi is not None else 'inf'}"
            errors.append(ConfigError(path, value, f"a number in {rng}"))
    choices = meta.get("choices")
    if choices is not None and isinstance(value, str) and value not in choices:
        errors.append(ConfigError(path, value, "one of " + ", ".join(map(repr, choices))))


def _convert(tp: Any, value: Any, path: str, meta: typing.Mapping, errors: list[ConfigError]) -> Any:
    origin = get_origin(tp)
    bad = object()
    result: Any = bad
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        sub: list[ConfigError] = []
        for arg in args:
            if arg is type(None):
                continue
            sub = []
            out = _convert(arg, value, path, meta, sub)
            if not sub:
                return out
        errors.append(ConfigError(path, value, describe(tp)))
        return None
    if tp is bool:
        result = value if isinstance(value, bool) else bad
    elif tp is int:
        result = value if isinstance(value, int) and not isinstance(value, bool) else bad
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                result = float(value)
            except OverflowError:  # an integer too large for a float
                result = float("inf")
        else:
            result = bad
    elif tp is str:
        result = value if isinstance(value, str) else bad
    elif origin is Literal:
        result = value if value in get_args(tp) and isinstance(value, type(get_args(tp)[0])) else bad
    elif origin in (list, tuple):
        args = get_args(tp)
        if isinstance(value, (list, tuple)):
            if origin is tuple and args and args[-1] is not Ellipsis:
                if len(value) != len(args):
                    errors.append(ConfigError(path, value, describe(tp)))
                    return None
                result = tuple(_convert(a, v, f"{path}[{i}]", meta, errors)
                               for i, (a, v) in enumerate(zip(args, value)))
            else:
                item_tp = args[0] if args else Any
                items = [_convert(item_tp, v, f"{path}[{i}]", meta, errors) if item_tp is not Any else v
                         for i, v in enumerate(value)]
                result = tuple(items) if origin is tuple else items
            return result
    elif origin is dict:
        if isinstance(value, dict):
            val_tp = get_args(tp)[1]
            return {str(k): _convert(val_tp, v, f"{path}.{k}", meta, errors) for k, v in value.items()}
    elif isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, dict):
            return _build(tp, value, path, errors)
    elif tp is Any:
        return value
    if result is bad:
        errors.append(ConfigError(path, value, describe(tp)))
        return None
    _check_bounds(result, meta, path, errors)
    return result


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


@functools.cache
def _fields(cls: type) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls) if f.init}


def build_fields(cls: type, data: dict, path: str = "",
                 allowed: typing.Collection[str] | None = None) -> dict[str, Any]:
    """Validate a partial update: some of ``cls``'s fields (``allowed``: which may be given,
    default all), each against its type and bounds.  Returns ``{field: value}`` or raises
    ConfigErrors naming every bad or unknown key."""
    hints, fields = _hints(cls), _fields(cls)
    names = set(fields) if allowed is None else set(allowed)
    prefix = f"{path}." if path else ""
    errors: list[ConfigError] = []
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            errors.append(ConfigError(f"{prefix}{key}", value,
                                      "known keys: " + ", ".join(sorted(names)) + " (unknown key)"))
            continue
        out[key] = _convert(hints[key], value, f"{prefix}{key}", fields[key].metadata, errors)
    if errors:
        raise ConfigErrors(errors)
    return out


def _build(cls: type, data: dict, path: str, errors: list[ConfigError]) -> Any:
    hints = _hints(cls)
    fields = _fields(cls)
    kwargs: dict[str, Any] = {}
    prefix = f"{path}." if path else ""
    for key, value in data.items():
        if key not in fields:
            errors.append(ConfigError(f"{prefix}{key}", value,
                                      "known keys: " + ", ".join(sorted(fields)) + " (unknown key)"))
            continue
        f = fields[key]
        kwargs[key] = _convert(hints[key], value, f"{prefix}{key}", f.metadata, errors)
    for name, f in fields.items():
        if name not in kwargs and f.default is _MISSING and f.default_factory is _MISSING:
            errors.append(ConfigError(f"{prefix}{name}", None, describe(hints[name]) + " (required)"))
    if any(e.path.startswith(path) for e in errors):
        # Fill the gaps (and the keys out of bounds) with defaults so the caller can keep
        # collecting problems: the class's own checks (a layer's mask names) still run.
        bad = {k for k in kwargs for e in errors
               if e.path == f"{prefix}{k}" or e.path.startswith((f"{prefix}{k}.", f"{prefix}{k}["))}
        try:
            return cls(**{k: v for k, v in kwargs.items() if v is not None and k not in bad})
        except ConfigError as err:  # a check of the class itself (a layer's mask names)
            errors.append(err)
            return None
        except Exception:  # noqa: BLE001 - the errors list already says what is wrong
            return None
    try:
        return cls(**kwargs)
    except ConfigError as err:
        errors.append(ConfigError(f"{prefix}{err.path}" if not err.path.startswith(prefix) else err.path,
                                  err.value, err.allowed))
    except (TypeError, ValueError) as err:
        errors.append(ConfigError(path or "<root>", data, str(err)))
    return None


def build(cls: type, data: dict, path: str = "") -> Any:
    """Validate ``data`` into an instance of dataclass ``cls`` or raise ConfigErrors."""
    errors: list[ConfigError] = []
    out = _build(cls, data, path, errors)
    if errors:
        raise ConfigErrors(errors)
    return out


def to_data(obj: Any) -> Any:
    """The plain-data (TOML-able) form of a config dataclass."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_data(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_data(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_data(v) for k, v in obj.items()}
    return obj


def opt(default: Any, doc: str = "", **meta: Any) -> Any:
    """A dataclass field with a default and documentation metadata (``min``, ``max``, ``choices``)."""
    if isinstance(default, (list, dict)):
        def factory(d: Any = default) -> Any:
            return type(d)(d)

        return dataclasses.field(default_factory=factory, metadata={"doc": doc, **meta})
    return dataclasses.field(default=default, metadata={"doc": doc, **meta})


@dataclasses.dataclass(frozen=True)
class NoOptions:
    """The options of a source or sink that has none of its own."""


__all__ = ["describe", "build_fields", "build", "to_data", "opt", "NoOptions"]
