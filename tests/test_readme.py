"""The README's generated blocks are what the code flies today, and its commands exist."""

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


sys.path.insert(0, str(ROOT))
from scripts import readme, results  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("name", list(dict.fromkeys(r[0] for r in results.ROWS)))
def test_the_results_table_is_what_flies_today(name):
    """One scenario a test, so that the suite's workers share the flying."""
    stale = results.check_scenario(name)
    assert not stale, f"README.md's results of {name} are stale (python scripts/results.py " \
        f"--write): {stale}"


def test_the_results_table_has_its_header_and_the_site_has_the_same():
    names = results.columns()
    header = "| scenario | measure | " + " | ".join(f"`{c}`" for c in names) + " | paper Fig. |"
    assert readme.block("results").splitlines()[0] == header
    # the site's copy is checked against the README's, which the slow tests fly
    assert readme.block("results", ROOT / "docs" / "results.md") == readme.block("results")


def test_readme_opens_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    assert blocks[0].strip() == "pip install . && quadmfc run square --ctrl ipd"
    assert blocks[1].strip() == 'pip install ".[test]" && pytest'
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install --quiet ".[test]"' in ci and "\npytest\n" in ci
