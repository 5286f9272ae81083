"""quadmfc report --quick: the page is whole, self-contained, says what was flown, opens with
the verdict, and works in a real browser (Chromium, through playwright), on screen and in
print. One quick report is made for all of it (about a minute)."""

import html
import re
import shutil
import subprocess
import sys
import tomllib

import pytest

from quadmfc import scenario
from quadmfc.studies import report


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    return None


@pytest.mark.slow
def test_the_quick_report(tmp_path):
    """One quick report (a minute or more), checked as a file, then in a real browser; the
    browser part is skipped, with its reason, only where no Chromium or playwright is."""
    made = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "report", str(made), "--quick"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    _whole_and_self_contained(made)
    for name in scenario.bundled():
        if report.events(scenario.load(name)):
            _every_event_inside_its_flight(made, name)
    chromium = _chromium()
    if chromium is None:
        pytest.skip("no Chromium on this machine (apt install chromium; .ci/run installs it)")
    sync = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    _in_a_real_browser(made, tmp_path, chromium, sync)


def _whole_and_self_contained(made):
    page = (made / "index.html").read_text()
    md = (made / "report.md").read_text()
    # self-contained: every image inline, nothing fetched from elsewhere
    sources = re.findall(r"src='([^']*)'", page)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "http" not in page.replace("http-equiv", "")
    for words in ("Verdict", "Results", "Tuning: every controller", "The bundled scenarios",
                  "Robustness", "The iPD's stability map", "Versions: quadmfc",
                  "[controller.pd_tuned]", "a smoke test"):
        assert words in html.unescape(page) and words in md
    # the verdict first, then the results table, then the first figure
    assert page.index("id='verdict'") < page.index("id='results'") < page.index("<figure")
    assert re.search(r"Verdict: the claim (holds|holds in part|does not hold)\.", md)
    assert "| scenario | RMSE(pd) / RMSE(ipd) | RMSE(pd_tuned) / RMSE(ipd_tuned) |" in md
    # every figure says what was flown and how to fly it again
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", page, re.S)
    assert len(captions) == len(sources) and all("Reproduce" in c for c in captions)
    # sentences computed from the numbers: a winner or a tie for rows, the hardest sweep point
    assert re.search(r"is best \(|tie for best|a tie\.", md)
    assert "the hardest point" in md
    for name in scenario.bundled():
        assert f"### {name}: " in md and (made / f"{name}.png").exists()


def _every_event_inside_its_flight(made, name):
    # the file the page points at is what flew: each event starts and ends inside the flight
    flown = scenario.load(str(made / "data" / f"quick-{name}.toml"))
    found = report.events(flown)
    assert len(found) == len(report.events(scenario.load(name)))
    assert all(end < flown.duration_s for _, end in found), (found, flown.duration_s)
    assert flown.duration_s < scenario.load(name).duration_s  # quick is shorter
    assert tomllib.loads((made / "data" / f"quick-{name}.toml").read_text())


def _in_a_real_browser(made, tmp_path, chromium, sync):
    with sync.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        errors = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto((made / "index.html").as_uri())
        # every image loads
        sizes = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, "
                                          "e.naturalWidth])")
        assert sizes and all(done and width > 0 for done, width in sizes), sizes
        # code spans render as code: a monospace face, not the text's
        fonts = page.evaluate("""() => [getComputedStyle(document.querySelector('p code'))
            .fontFamily, getComputedStyle(document.querySelector('p')).fontFamily]""")
        assert "mono" in fonts[0] and fonts[0] != fonts[1], fonts
        # the verdict is on screen before the first figure, the contents beside the text
        verdict = page.locator("#verdict").bounding_box()
        figure = page.locator("figure").first.bounding_box()
        assert verdict["y"] < figure["y"] and verdict["y"] < 1000
        assert page.locator("nav#toc a[href='#verdict']").is_visible()
        # every contents link leads to a heading on the page
        targets = page.eval_on_selector_all("nav#toc a", "els => els.map(e => "
                                            "!!document.getElementById(e.hash.slice(1)))")
        assert targets and all(targets)
        # in print: no contents column, no figure or table split across pages
        page.emulate_media(media="print")
        assert not page.locator("nav#toc").is_visible()
        assert page.evaluate("getComputedStyle(document.querySelector('figure'))"
                             ".breakInside") == "avoid"
        pdf = page.pdf(path=str(tmp_path / "report.pdf"), format="A4")
        assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page") > 3
        browser.close()
    assert not errors, errors
