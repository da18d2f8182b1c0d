"""The README's picture of the viewer: ``python -m tests.view_screenshot [PNG]``.

Runs the pneumatic quarter car over its bump (in a fresh process: it loads our FMUs),
writes its page, opens it in headless Chromium, zooms onto the bump by dragging across
a panel and takes the screenshot. tests/test_view_browser.py runs the same
:func:`take` (into out/view/), so the picture in docs/img is what the test saw.
"""
from __future__ import annotations

import sys
from pathlib import Path

from tests.browser import Browser, drag_zoom
from tests.fresh import ROOT, run_fresh

SYSTEM = ROOT / "examples" / "quarter_car_pneumatic.ssd"
README_PNG = ROOT / "docs" / "img" / "viewer_quarter_car_pneumatic.png"


def run(csv: Path, stop: float = 1.5) -> Path:
    run_fresh("tests.view_tasks:run_system", str(SYSTEM), stop, str(csv))
    return csv


def take(browser: Browser, csv: Path, png: Path):
    """Open the page of ``csv``, zoom onto 0.45-1.05 s; return (requests, console)."""
    from cosim.view import view

    page = view(csv)
    seen = browser.open(page)
    drag_zoom(browser, 'div.panel[data-comp="car"][data-unit="m/s2"]', 0.45, 1.05)
    browser.wait("window.cosimView.range[1] - window.cosimView.range[0] < 0.7")
    browser.js("document.getElementById('main').scrollTop = 0;")
    png.parent.mkdir(parents=True, exist_ok=True)
    browser.driver.save_screenshot(str(png))
    return page, seen


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    png = Path(argv[0]) if argv else README_PNG
    csv = run(ROOT / "out" / "view" / "quarter_car_pneumatic_readme.csv")
    browser = Browser(width=1400, height=860)
    try:
        take(browser, csv, png)
    finally:
        browser.close()
    print(f"written {png}")


if __name__ == "__main__":
    main()
