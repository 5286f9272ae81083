"""The documentation: its generated blocks are what the code says today, every ``quadmfc``
command it shows exists with the options it uses, nothing points outside the repository, and
(when mkdocs is installed) the site builds with ``--strict``."""

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import click
import pytest
import typer.main

from quadmfc.cli import app

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scripts import docs as docs_script  # noqa: E402
from scripts import readme  # noqa: E402

PAGES = sorted((ROOT / "docs").glob("*.md"))
# every text a user reads: the site's pages, the README and the contribution guide
TEXTS = [*PAGES, ROOT / "README.md", ROOT / "CONTRIBUTING.md"]


def test_generated_blocks_are_current():
    assert docs_script.stale() == [], "run python scripts/docs.py --write"


@pytest.mark.parametrize("page, name", [(p, n) for p, b in docs_script.BLOCKS.items() for n in b])
def test_a_stale_block_is_found(tmp_path, monkeypatch, page, name):
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    readme.replace(name, "an old text", tmp_path / "docs" / page)
    monkeypatch.setattr(docs_script, "DOCS", tmp_path / "docs")
    assert docs_script.stale() == [f"docs/{page}: {name}"]


def test_a_missing_block_is_found(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    (tmp_path / "docs" / "loop.md").write_text("# The loop\n")
    monkeypatch.setattr(docs_script, "DOCS", tmp_path / "docs")
    assert docs_script.stale() == ["docs/loop.md: signals"]


def test_every_page_is_in_the_nav():
    nav = set(re.findall(r":\s*(\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M))
    assert nav == {p.name for p in PAGES}


def _commands(text: str) -> list[str]:
    """The ``quadmfc ...`` command lines of the bash blocks, and the inline code that starts
    with ``quadmfc ``, continuation lines joined."""
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            lines += [part.strip() for part in re.split(r"&&|\|", line)]
    lines += re.findall(r"(?<!`)`(quadmfc [^`]+)`", text)
    return [line for line in lines if line.startswith("quadmfc ")]


def _options(command: click.Command) -> set[str]:
    return {o for p in command.params for o in (*p.opts, *p.secondary_opts)} | {"--help"}


CASES = [(path.relative_to(ROOT).as_posix(), line)
         for path in TEXTS for line in _commands(path.read_text())]


def test_the_docs_show_commands():
    assert len(CASES) > 30


def _problems(line: str) -> list[str]:
    """What is wrong with a ``quadmfc ...`` line: an unknown command or option."""
    group = typer.main.get_command(app)
    words = shlex.split(line, comments=True)[1:]
    if words[0].startswith("-"):  # quadmfc --version, quadmfc --help
        return [] if words[0] in _options(group) else [f"no option {words[0]!r}"]
    if words[0] not in group.commands:
        return [f"no command {words[0]!r}"]
    known = _options(group.commands[words[0]])
    return [f"no option {w!r} for {words[0]}" for w in words[1:]
            if w.startswith("-") and w != "-" and w.split("=")[0] not in known]


@pytest.mark.parametrize("where, line", CASES)
def test_every_command_shown_exists(where, line):
    assert _problems(line) == [], f"{where}: {line}"


@pytest.mark.parametrize("line, problem", [
    ("quadmfc fly square", "no command 'fly'"),
    ("quadmfc run square --ctrl ipd --speed 2", "no option '--speed' for run"),
    ("quadmfc sweep payload --grid=payload.mass_kg=0:1:3 --sample 4",
     "no option '--sample' for sweep"),
    ("quadmfc --verbose", "no option '--verbose'"),
])
def test_a_wrong_command_is_found(line, problem):
    assert _problems(line) == [problem]


OUTSIDE = re.compile(r"(?<![.\w])\.\./|shared/paper|NOTES\.md|file://|(?<![\w.~])/(work|home|Users|tmp)/")


@pytest.mark.parametrize("path", [*TEXTS, ROOT / "mkdocs.yml", ROOT / "CITATION.cff"],
                         ids=lambda p: p.name)
def test_nothing_points_outside_the_repository(path):
    found = [m.group(0) for m in OUTSIDE.finditer(path.read_text())]
    assert found == [], f"{path.name} refers to files outside the repository: {found}"


@pytest.mark.parametrize("path", [ROOT / "README.md", ROOT / "CONTRIBUTING.md"],
                         ids=lambda p: p.name)
def test_the_links_outside_the_site_resolve(path):
    """mkdocs checks the site's own links; these texts are read on the repository's page."""
    links = [link.split("#")[0] for link in re.findall(r"\]\(([^)\s]+)\)", path.read_text())
             if not re.match(r"[a-z]+:", link) and not link.startswith("#")]
    assert [link for link in links if not (ROOT / link).exists()] == []


def test_the_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs", reason='the docs extra is not installed: pip install ".[docs]"')
    pytest.importorskip("material", reason="mkdocs-material is not installed")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings is not installed")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "index.html").read_text().count("with_controller") > 0
