"""Hand-edited and truncated policy files: one error naming the field (exit 2 in the CLI),
never a traceback, a NaN command blamed on the flight, or a policy flown on gains it lacks."""

import subprocess
import sys

import numpy as np
import pytest

from quadmfc.controllers import policy
from quadmfc.resources import policy_path
from quadmfc.schema import ConfigError


def edited(path, **changes):
    """The shipped policy's file with ``changes`` (None: the field removed)."""
    with np.load(policy_path(policy.SHIPPED), allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    np.savez(path, **{k: v for k, v in data.items() if v is not None})
    return str(path)


@pytest.mark.parametrize(("change", "named"), [
    (dict(W0="complex"), "W0"),               # was flown on its real part, with a warning
    (dict(base_kp=None), "base_kp"),          # base "pd" on zero gains: no PD at all
    (dict(base_kd=None), "base_kd"),
    (dict(base_kp=np.array([0.0, 1.5, 3.0])), "base_kp"),
    (dict(obs_clip=np.nan), "obs_clip"),      # every command NaN: a controller_error
    (dict(obs_clip=-1.0), "obs_clip"),        # clipped every observation to its bounds
    (dict(obs_eps=-1.0), "obs_eps"),
    (dict(n_layers=1.7), "n_layers"),         # was int(1.7) = 1
    (dict(n_layers=10 ** 9), "n_layers"),     # would have listed 2e9 field names
])
def test_a_hand_edited_policy_file_is_one_error_naming_the_field(tmp_path, change, named):
    if change.get("W0") == "complex":
        with np.load(policy_path(policy.SHIPPED)) as z:
            change = dict(W0=z["W0"] * (1 + 1j))
    path = edited(tmp_path / "p.npz", **change)
    with pytest.raises(ConfigError) as err:
        policy.load(path)
    assert f": {named}:" in str(err.value) and "\n" not in str(err.value)


def test_a_truncated_policy_file_is_exit_2_and_one_line(tmp_path):
    data = policy_path(policy.SHIPPED).read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])  # was a BadZipFile traceback
    proc = subprocess.run(
        [sys.executable, "-m", "quadmfc", "run", "hover", "--ctrl", "mine", "--no-record",
         "--json", "out.json", "--set", 'controller.mine.kind="policy"',
         "--set", 'controller.mine.file="cut.npz"'],
        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "controller.mine.file" in lines[0], proc.stderr
    assert not (tmp_path / "out.json").exists()
    with pytest.raises(ConfigError, match="cannot read"):
        policy.load(str(tmp_path / "cut.npz"))
