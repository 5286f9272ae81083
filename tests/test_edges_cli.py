"""The command's own edges: stdout that cannot be written, MuJoCo's log, what `show` and the
`wrote` lines print."""

import codecs
import subprocess
import sys
import tomllib

import pytest

from quadmfc import scenario


def cli(*args, cwd, stdout=subprocess.PIPE, **kw):
    return subprocess.run([sys.executable, "-m", "quadmfc", *args], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, cwd=cwd, timeout=120, **kw)


@pytest.mark.parametrize("args", [["--help"], ["controllers"], ["scenarios"], ["--version"],
                                  ["show", "hover"]])
def test_stdout_full_or_closed_is_one_line_and_exit_1(tmp_path, args):
    with open("/dev/full", "w") as full:
        proc = cli(*args, cwd=tmp_path, stdout=full)
    assert (proc.returncode, proc.stderr) == (
        1, "quadmfc: error: stdout: cannot write: No space left on device\n")
    # `quadmfc scenarios >&-`: the command starts with no stdout at all
    closed = subprocess.run(["sh", "-c", 'exec "$0" -m quadmfc "$@" >&-', sys.executable, *args],
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, timeout=120)
    assert (closed.returncode, closed.stderr) == (
        1, "quadmfc: error: stdout: cannot write: it is closed\n")


UNSTABLE = """
import quadmfc
s = quadmfc.load("hover", ["duration_s=0.6", "aero.body_drag_linear_nspm=1e30"])
print(quadmfc.fly(s, "pd").status[0].code)
"""


def test_mujoco_warns_on_stderr_from_the_api_never_into_a_log_file(tmp_path):
    proc = subprocess.run([sys.executable, "-c", UNSTABLE], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "diverged"
    assert "The simulation is unstable" in proc.stderr
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


HOSTILE = "a\u2028b\u2029c\u202ed\u2066e\x85f\x9bg\x1b[31mh\x07i\u200bj\U000e0001k\u00e9"


def test_show_escapes_what_it_cannot_print_and_reads_back_the_same(tmp_path):
    path = tmp_path / "s.toml"
    escaped = "".join(c if c.isprintable() else f"\\U{ord(c):08x}" for c in HOSTILE)
    path.write_text(f'description = "{escaped}"\n', encoding="utf-8")
    proc = cli("show", str(path), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert all(c.isprintable() or c == "\n" for c in proc.stdout)
    assert '"a\\u2028b\\u2029c\\u202ed\\u2066e\\u0085f\\u009bg\\u001b[31mh\\u0007i\\u200bj' \
           '\\U000e0001ké"' in proc.stdout
    assert tomllib.loads(proc.stdout)["description"] == HOSTILE
    assert scenario.parse(proc.stdout.encode(), path) == scenario.load(str(path))


def test_wrote_names_the_real_file_escaped_not_stripped(tmp_path):
    name = "\x1b[31mred\u2028.json"
    proc = cli("run", "hover", "--set", "duration_s=0.2", "--no-record", "--json", name,
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == [name]
    wrote = [line for line in proc.stdout.splitlines() if line.startswith("wrote ")]
    assert wrote == ["wrote \\x1b[31mred\\u2028.json"]
    assert codecs.decode(wrote[0][len("wrote "):], "unicode_escape") == name


def test_an_unwritable_escaped_path_is_named_escaped(tmp_path):
    (tmp_path / "\x1b[1mfile").write_text("")
    proc = cli("run", "hover", "--no-record", "--json", "\x1b[1mfile/r.json", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--json \\x1b[1mfile/r.json: cannot write there" in lines[0]
