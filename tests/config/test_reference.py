"""configs/faced.toml documents every key: it is exactly what the schemas generate, and valid."""

from pathlib import Path

from faced import config
from faced.configdoc import reference

REF = Path(__file__).resolve().parents[2] / "configs" / "faced.toml"


def test_reference_config_is_current():
    assert REF.read_text() == reference(), "run: .venv/bin/faced config reference > configs/faced.toml"


def test_reference_config_is_a_valid_config():
    assert config.check_file(REF) == []


def _option_tables(cls: type, prefix: str):
    """(header, options class) of every options table nested in ``cls``, recursively."""
    import dataclasses

    for f in dataclasses.fields(cls):
        base = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        if dataclasses.is_dataclass(base) and not isinstance(base, type):
            yield f"{prefix}.{f.name}", type(base)
            yield from _option_tables(type(base), f"{prefix}.{f.name}")


def test_every_key_is_documented_and_nested_options_are_tables_of_their_own():
    """A user editing the reference finds each option of the retarget pipeline and the trackers
    on its own line with its doc above it (they were one inline table of ~1,600 characters)."""
    import dataclasses
    import re

    from faced import sources

    lines = REF.read_text().splitlines()
    for i, line in enumerate(lines):
        if re.match(r"^[A-Za-z_]\w* = ", line):
            assert lines[i - 1].startswith("#"), f"line {i + 1} has no doc above it: {line[:80]}"
    webcam = sources.load("webcam").Options
    tables = list(_option_tables(webcam, "sources.webcam"))
    assert {"sources.webcam.retarget", "sources.webcam.retarget.neutral", "sources.webcam.retarget.gaze",
            "sources.webcam.retarget.filters.brows", "sources.webcam.dlib"} <= {h for h, _ in tables}
    for header, cls in tables:
        assert f"[{header}]" in lines, f"[{header}] is not a table of its own"
        start = lines.index(f"[{header}]")
        end = next((j for j in range(start + 1, len(lines)) if lines[j].startswith("[")), len(lines))
        keys = {ln.split(" = ", 1)[0] for ln in lines[start + 1:end] if re.match(r"^[A-Za-z_]\w* = ", ln)}
        nested = {h.rsplit(".", 1)[1] for h, _ in tables if h.rsplit(".", 1)[0] == header}
        want = {f.name for f in dataclasses.fields(cls) if f.init} - nested
        assert want <= keys | {ln.split(" = ")[0][2:] for ln in lines[start + 1:end] if ln.startswith("# ") and
                               ln.endswith(" = (unset)")}, (header, want - keys)


def test_the_reference_reads_in_a_terminal():
    """Docs wrap, long arrays span lines, a table of tables is dotted keys: no line over 100
    characters (lipsync's mapping was 219, learned_channels 286, docs up to 312), and a
    table of tables as dotted keys parses to the option's default."""
    from faced.configdoc import WIDTH

    long = [(i + 1, len(ln)) for i, ln in enumerate(REF.read_text().splitlines()) if len(ln) > WIDTH]
    assert WIDTH == 100 and long == [], long
    import tomllib

    from faced.sources import lipsync

    ref = tomllib.loads(REF.read_text())

    assert ref["sources"]["lipsync"]["mapping"] == lipsync.LipsyncOptions().mapping


def test_a_long_array_spans_lines_between_its_items():
    """A long array is broken between items only: textwrap broke it at any space, inside a
    string (TOML's basic strings end at the line) or an inline table (one line in TOML)."""
    import tomllib
    from dataclasses import dataclass, field

    from faced.configdoc import WIDTH, _fields

    words = ["the text about to be spoken, " * 2, "a b", "c  d"] * 4
    tables = [{"name": "smile left and right", "position": [0.25, -0.5]}] * 6

    @dataclass
    class Opts:
        words: list = field(default_factory=lambda: list(words), metadata={"doc": "strings with spaces"})
        tables: list = field(default_factory=lambda: list(tables), metadata={"doc": "inline tables"})

    lines = _fields(Opts)
    assert max(len(ln) for ln in lines) <= WIDTH and len(lines) > 6, lines
    assert tomllib.loads("\n".join(lines)) == {"words": words, "tables": tables}
