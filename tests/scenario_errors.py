"""A scenario file's one-line error: shared by the tests of the tables that add checks."""

import pytest

import quadmfc
from quadmfc.schema import ConfigError


def assert_names_key(tmp_path, text: str, key: str) -> None:
    """Loading a scenario file of ``text`` is a ConfigError of one line, naming the file and
    ``key`` first."""
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        quadmfc.load(str(f))
    assert "\n" not in str(err.value) and str(err.value).startswith(f"{f}: {key}:")
