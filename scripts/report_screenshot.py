"""The top of the quick report as a reader's browser shows it, for the docs site.

    python scripts/report_screenshot.py [FOLDER]    # default: make a quick report first

Opens ``FOLDER/index.html`` (made by ``quadmfc report FOLDER --quick`` if FOLDER is not given)
in headless Chromium through playwright, 1400 x 1000 CSS pixels, and writes
``docs/report-top.png``. Needs Chromium (Debian: ``apt install chromium``) and playwright
(the test extra).
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "report-top.png"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", nargs="?", type=Path, help="a report folder (default: make one)")
    a = p.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("report_screenshot.py: no Chromium found (apt install chromium)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        folder = a.folder
        if folder is None:
            folder = Path(tmp) / "report"
            subprocess.run([sys.executable, "-m", "quadmfc", "report", str(folder), "--quick",
                            "-q"], check=True)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto((folder / "index.html").resolve().as_uri())
            page.screenshot(path=str(OUT))
            browser.close()
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
