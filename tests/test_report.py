"""quadmfc report --quick: the page is whole, self-contained, and says what was flown."""

import html
import re
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_quick_report_is_whole_and_self_contained(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadmfc", "report", str(tmp_path / "r"),
                           "--quick"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "r" / "index.html").read_text()
    md = (tmp_path / "r" / "report.md").read_text()
    # self-contained: every image inline, nothing fetched from elsewhere
    sources = re.findall(r"src='([^']*)'", page)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "http" not in page.replace("http-equiv", "")
    for words in ("Tuning: every controller", "The bundled scenarios", "Robustness",
                  "The iPD's stability map", "Versions: quadmfc", "[controller.pd_tuned]"):
        assert words in html.unescape(page) and words in md
    # every figure says what was flown and how to fly it again
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", page, re.S)
    assert len(captions) == len(sources) and all("Reproduce" in c for c in captions)
    # sentences computed from the numbers: a winner or a tie for rows, the hardest sweep point
    assert re.search(r"is best \(|tie for best|a tie\.", md)
    assert "the hardest point" in md
    for name in ("hover", "square", "payload", "setpoint"):
        assert f"## {name}: " in md and (tmp_path / "r" / f"{name}.png").exists()
