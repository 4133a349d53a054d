"""Generate the documented reference config (configs/faced.toml) from the schemas.

Every key of every table, source kind and sink kind, with its default and its one-line
doc, so the reference never drifts from the code (tests/config/test_reference.py checks).
"""

from __future__ import annotations

import dataclasses
import textwrap
from typing import Any

import tomli_w

from faced import config, schema, sinks, sources
from faced.core.fusion import Layer


#: The reference's lines are at most this wide where TOML allows (a doc wraps onto more
#: comment lines, a long array onto more lines, a long table of tables becomes dotted keys;
#: they were up to 2,000 characters).  One inline table or one string may still be longer.
WIDTH = 100

_DEFAULT_NOTE = {True: "# (in the embedded default)",
                 False: "# (not in the embedded default: add the table to use it)"}


def _key(k: str) -> str:
    return tomli_w.dumps({k: 0}).split("=", 1)[0].strip()


def _toml(v: Any) -> str:
    if isinstance(v, dict):  # inline, so the reference keeps one line per key
        return "{ " + ", ".join(f"{_key(k)} = {_toml(x)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return tomli_w.dumps({"k": v}).split("=", 1)[1].strip()


def _fmt(v: Any) -> str:
    """One TOML value as it stands after ``key = ``."""
    try:
        return _toml(schema.to_data(v))
    except TypeError:
        return '""'


def _pack(items: list[str], width: int) -> list[str]:
    """Items (each whole: a string or an inline table may hold spaces, and TOML lets
    neither span lines; textwrap broke them there) joined by spaces in lines of about width."""
    lines: list[str] = []
    for it in items:
        if lines and len(lines[-1]) + 1 + len(it) <= width:
            lines[-1] += " " + it
        else:
            lines.append(it)
    return lines


def _assign(name: str, v: Any, indent: str = "") -> list[str]:
    """``name = value`` in lines of at most WIDTH where TOML allows: a long array over
    several lines, a long table of tables as one dotted key per entry."""
    line = f"{indent}{name} = {_fmt(v)}"
    if len(line) <= WIDTH:
        return [line]
    try:
        data = schema.to_data(v)
    except TypeError:
        return [line]
    if isinstance(data, (list, tuple)) and data:
        items = _pack([_toml(x) + "," for x in data], WIDTH - len(indent) - 4)
        return [f"{indent}{name} = ["] + [f"{indent}    {it}" for it in items] + [f"{indent}]"]
    if isinstance(data, dict) and data and all(isinstance(x, dict) for x in data.values()):
        return [f"{indent}{name}.{_key(k)} = {_toml(x)}" for k, x in data.items()]
    return [line]


def _default(f: dataclasses.Field, defaults: dict | None) -> Any:
    if f.default is not dataclasses.MISSING:
        d = f.default
    elif f.default_factory is not dataclasses.MISSING:
        d = f.default_factory()
    else:
        d = None
    if defaults and f.name in defaults:
        d = defaults[f.name]
    return d


def _nested(f: dataclasses.Field) -> type | None:
    """The options class of a field whose value is itself an options table (the retarget
    pipeline's stages, a tracker's options), else None."""
    base = f.default if f.default is not dataclasses.MISSING else (
        f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
    return type(base) if dataclasses.is_dataclass(base) and not isinstance(base, type) else None


def _doc_line(f: dataclasses.Field, indent: str = "") -> str:
    doc = f.metadata.get("doc", "")
    rng = ""
    if "min" in f.metadata or "max" in f.metadata:
        rng = f" [{f.metadata.get('min', '-inf')} .. {f.metadata.get('max', 'inf')}]"
    elif f.metadata.get("choices"):
        rng = " [" + " | ".join(str(c) for c in f.metadata["choices"]) + "]"
    if not (doc or rng):
        return f"{indent}#"
    return "\n".join(textwrap.wrap(f"{doc}{rng}", WIDTH, initial_indent=f"{indent}# ", subsequent_indent=f"{indent}# ",
                                   break_long_words=False, break_on_hyphens=False))


def _fields(cls: type, defaults: dict | None = None, indent: str = "",
            subtables: list | None = None) -> list[str]:
    """One line of doc and one ``key = default`` per field of ``cls``.  A field that is an
    options table of its own goes to ``subtables`` (name, class, defaults, doc) when given,
    to be written as a [table] of its own after the keys (every key documented); without
    ``subtables`` it is written inline."""
    lines = []
    for f in dataclasses.fields(cls):
        if not f.init or (cls is Layer and f.name == "name"):
            continue
        d = _default(f, defaults)
        sub = _nested(f)
        if subtables is not None and sub is not None and (d is None or isinstance(d, dict)
                                                          or dataclasses.is_dataclass(d)):
            given = d if isinstance(d, dict) else None
            subtables.append((f.name, sub, given, _doc_line(f)))
            continue
        lines.append(_doc_line(f, indent))
        if d is None and f.default is None:   # an optional key, unset by default
            lines.append(f"{indent}# {f.name} = (unset)")
            continue
        lines += _assign(f.name, d, indent) if d is not None else [f'{indent}{f.name} = ""']
    return lines


def _table(name: str, parts: list[tuple[type, dict | None]]) -> list[str]:
    """``[name]`` with the keys of every class in ``parts``, then each nested options
    table as ``[name.key]``, recursively (TOML: a table's own keys come before its
    sub-tables)."""
    subs: list = []
    lines = [f"[{name}]"]
    for cls, defaults in parts:
        lines += _fields(cls, defaults, subtables=subs)
    for key, cls, defaults, doc in subs:
        lines += ["", doc] + _table(f"{name}.{key}", [(cls, defaults)])
    return lines


def _summary(cls: type) -> str:
    import sys

    doc = sys.modules[cls.__module__].__doc__ or cls.__doc__ or cls.__name__
    return " ".join(doc.strip().split("\n\n")[0].split())


def reference() -> str:
    data = config.default_data()
    out = ["# faced reference configuration: every key, its default and what it does.",
           "# Generated by `faced config reference` from the code; do not edit by hand.",
           "# A config file needs only the keys it changes: it is merged over the embedded",
           "# default (faced/defaults.toml).  Validate with `faced check-config FILE`.", ""]
    for table, cls in (("daemon", config.DaemonConfig), ("control", config.ControlConfig),
                       ("osc_input", config.OscInputConfig)):
        out += _table(table, [(cls, data.get(table))])
        out.append("")
    out += ["# ---- sources -----------------------------------------------------------------",
            "# Every [sources.NAME] table has the layer keys below plus its kind's own keys.",
            "# kind defaults to NAME.  Layer keys (defaults differ per kind, shown per table):",
            ""]
    default_sources = data.get("sources", {})
    for kind in sources.kinds():
        try:
            src_cls = sources.load(kind)
        except Exception as err:  # noqa: BLE001 - an adapter whose library is missing
            out.append(f"# [sources.{kind}]: not available here ({type(err).__name__}: {err})\n")
            continue
        in_default = kind in default_sources
        out.append(f"# {_summary(src_cls)}")
        out.append(_DEFAULT_NOTE[in_default])
        layer_defaults = {"kind": kind, **src_cls.LAYER_DEFAULTS, **default_sources.get(kind, {})}
        opt_defaults = {k: v for k, v in default_sources.get(kind, {}).items()}
        out += _table(f"sources.{kind}", [(config.SourceKeys, layer_defaults), (Layer, layer_defaults),
                                          (src_cls.Options, opt_defaults)])
        out.append("")
    out += ["# ---- sinks -------------------------------------------------------------------", ""]
    default_sinks = data.get("sinks", {})
    for kind in sinks.kinds():
        sink_cls = sinks.load(kind)
        in_default = kind in default_sinks
        out.append(f"# {_summary(sink_cls)}")
        out.append(_DEFAULT_NOTE[in_default])
        out += _table(f"sinks.{kind}", [(sink_cls.Options, default_sinks.get(kind, {}))])
        out.append("")
    return "\n".join(out).rstrip() + "\n"


__all__ = ["reference"]
