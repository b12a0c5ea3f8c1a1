"""report.html in a real headless browser (Chromium from Debian's packages): it loads without a
console message, fetching nothing, and a screenshot shows the first figure.

CI installs Chromium (.ci/run) and sets CI: there a missing browser fails the test. Locally,
without CI set, it is skipped when Chromium is not installed.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mca_cli.cli import main
from mca_cli.render.timeplots import CONFIG_STYLES

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-logging=stderr", "--v=0"]
TRACE_BLUE = (0x1F, 0x77, 0xB4)   # actuator l1's colour in actuators.png; the page itself never uses it


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found
    if os.environ.get("CI"):
        pytest.fail("Chromium is not installed (CI must install it: .ci/run)")
    pytest.skip("Chromium is not installed (apt-get install chromium); CI runs this check")


def load(page: Path, tmp_path: Path, width=1280, height=1800) -> tuple[list[str], np.ndarray]:
    """The console messages (every level) and the screenshot (h, w, 3 in 0..255) of a page."""
    import matplotlib.image as mpimg

    shot = tmp_path / f"{page.stem}.png"
    profile = tmp_path / f"profile-{page.stem}"   # a fresh user-data-dir each time
    res = subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
                          f"--screenshot={shot}", page.resolve().as_uri()],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and shot.exists(), res.stderr[-2000:]
    console = [line for line in res.stderr.splitlines() if ":CONSOLE" in line]
    img = mpimg.imread(shot)[..., :3]
    return console, np.rint(img * 255).astype(int)


def colour_pixels(img: np.ndarray, rgb, tol=12) -> np.ndarray:
    return (np.abs(img - np.array(rgb)) <= tol).all(axis=-1)


def test_the_browser_check_sees_console_errors_and_missing_figures(tmp_path):
    """The two checks below can fail: a script error is caught, and a page whose figure is
    gone shows none of the figure's colour."""
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><p>x</p><script>throw new Error('boom')</script></body></html>")
    console, img = load(bad, tmp_path)
    assert any("boom" in line for line in console)
    assert colour_pixels(img, TRACE_BLUE).sum() == 0


def test_replay_report_html_loads_clean_and_shows_the_first_figure(tmp_path):
    out = tmp_path / "r"
    assert main(["replay", str(LAP), "--out", str(out), "-q", "--algorithm", "classical"]) == 0
    page = out / "report.html"
    console, img = load(page, tmp_path, height=3600)
    assert console == []
    blue = colour_pixels(img, TRACE_BLUE)
    # the first figure, actuators.png, follows the summary and the report's tables: its l1
    # trace is on the page (~300 pixels of it at this width)
    assert blue.sum() > 200, blue.sum()
    # the same page with the figure's data taken out shows no trace: the pixels were the figure's
    text = page.read_text(encoding="utf-8")
    stripped = tmp_path / "stripped.html"
    stripped.write_text(re.sub(r'src="data:image/png;base64,[^"]+"', 'src="data:image/png;base64,"', text),
                        encoding="utf-8")
    _, img2 = load(stripped, tmp_path, height=3600)
    assert colour_pixels(img2, TRACE_BLUE).sum() == 0


def test_study_report_html_loads_clean(tmp_path):
    out = tmp_path / "s"
    hw = ROOT / "sample_drives" / "comma2k19_highway.csv"
    assert main(["study", str(hw), "--out", str(out), "-q", "--plot-format", "svg", "--no-optimal",
                 "--no-tuned"]) == 0
    console, img = load(out / "report.html", tmp_path, height=3600)
    assert console == []
    # the inline SVG (below the study's tables): the configurations' colours are drawn
    red = tuple(int(CONFIG_STYLES["classical-default"]["color"][k:k + 2], 16) for k in (1, 3, 5))
    assert colour_pixels(img, red).sum() > 200   # classical-default's vermillion
