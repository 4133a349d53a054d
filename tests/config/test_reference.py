"""configs/faced.toml documents every key: it is exactly what the schemas generate, and valid."""

from pathlib import Path

from faced import config
from faced.configdoc import reference

REF = Path(__file__).resolve().parents[2] / "configs" / "faced.toml"


def test_reference_config_is_current():
    assert REF.read_text() == reference(), "run: .venv/bin/faced config reference > configs/faced.toml"


def test_reference_config_is_a_valid_config():
    assert config.check_file(REF) == []
