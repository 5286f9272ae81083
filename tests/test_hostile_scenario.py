"""A duration whose tick count overflows is one error naming duration_s (was an
OverflowError traceback from the loop's build)."""

import subprocess
import sys

import pytest

import quadmfc


@pytest.mark.parametrize("duration", ["1e308", "1e11"])
def test_an_overflowing_duration_is_one_error_naming_it(tmp_path, duration):
    with pytest.raises(quadmfc.ConfigError, match="duration_s"):
        quadmfc.load("hover", overrides=[f"duration_s={duration}"])
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "run", "hover", "--ctrl", "pd",
                           "--no-record", "--json", "out.json", "--set",
                           f"duration_s={duration}"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "duration_s" in lines[0], proc.stderr
    assert not (tmp_path / "out.json").exists()
