"""A real headless Chromium (Debian's), driven by Selenium, for the page tests.

``session()`` starts one browser for a test module; ``Browser.open(path)`` loads a page
from file:// and returns what the browser did meanwhile: every request it made (from
the DevTools network log: the page's own file is the only one a cosim page may make)
and every console message. The browser resolves no host name at all
(``--host-resolver-rules``), so a request that slipped through would fail, and still
show in the log.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("PNEUSIM_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("PNEUSIM_CHROMEDRIVER", "/usr/bin/chromedriver")
ROOT = Path(__file__).resolve().parent.parent
SHOTS = ROOT / "out" / "view"


def available() -> bool:
    return Path(CHROMIUM).is_file() and Path(CHROMEDRIVER).is_file()


class Browser:
    def __init__(self, width=1400, height=1000):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile = tempfile.mkdtemp(prefix="pneusim_chromium_")
        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        for arg in ("--headless=new", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--disable-component-update",
                    "--disable-sync", "--no-first-run", "--disable-extensions",
                    "--disable-default-apps", f"--user-data-dir={self.profile}",
                    f"--window-size={width},{height}",
                    "--host-resolver-rules=MAP * ~NOTFOUND"):
            opts.add_argument(arg)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
        self.driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
        self.driver.set_page_load_timeout(60)
        self.driver.get("about:blank")  # the browser's own start-up pages load meanwhile
        time.sleep(0.5)
        self._drain()

    def close(self):
        try:
            self.driver.quit()
        finally:
            shutil.rmtree(self.profile, ignore_errors=True)

    def _drain(self):
        requests = []
        for entry in self.driver.get_log("performance"):
            msg = json.loads(entry["message"])["message"]
            if msg["method"] == "Network.requestWillBeSent":
                requests.append(msg["params"]["request"]["url"])
        console = [(e["level"], e["message"]) for e in self.driver.get_log("browser")]
        return requests, console

    def open(self, path, ready="window.cosimView && window.cosimView.ready", timeout=60):
        """Load ``path`` from file://, wait until ``ready`` (JS) holds; return the
        requests made and the console messages."""
        self._drain()  # what came before this page
        self.driver.get(Path(path).resolve().as_uri())
        self.wait(ready, timeout)
        time.sleep(0.2)  # late console messages
        return self._drain()

    def js(self, script, *args):
        return self.driver.execute_script(script, *args)

    def wait(self, condition, timeout=30):
        t0 = time.monotonic()
        while not self.js(f"return !!({condition});"):
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"the page never had {condition}")
            time.sleep(0.05)

    def shot(self, name) -> Path:
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / f"{name}.png"
        self.driver.save_screenshot(str(path))
        return path


def session():
    """A module's browser (a pytest fixture body); skipped only without Chromium."""
    if not available():
        pytest.skip(f"no Chromium at {CHROMIUM} with {CHROMEDRIVER} "
                    "(apt-get install chromium chromium-driver)")
    browser = Browser()
    try:
        yield browser
    finally:
        browser.close()


def assert_offline(page, requests, console):
    """The page asked for nothing but itself (data: URLs are in the page) and logged
    no error."""
    own = Path(page).resolve().as_uri()
    assert requests and requests[0] == own, requests[:3]
    others = [u for u in requests if u != own and not u.startswith("data:")]
    assert not others, f"requests besides the page itself: {others[:5]}"
    errors = [m for level, m in console if level in ("SEVERE", "ERROR")]
    assert not errors, errors


def drag_zoom(browser, selector, t0, t1):
    """Zoom the Plotly plot at ``selector`` onto [t0, t1] as a user does: press the
    mouse at t0 on its plot area, drag to t1, release."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    plot = browser.driver.find_element(By.CSS_SELECTOR, selector)
    drag = plot.find_element(By.CSS_SELECTOR, ".nsewdrag")
    browser.js("arguments[0].scrollIntoView({block: 'center'});", plot)
    # pixel of a time on the drag area, from Plotly's own axis (offsets from its centre)
    x0, x1, width, height = browser.js(
        "var xa = arguments[0]._fullLayout.xaxis, r = arguments[1].getBoundingClientRect();"
        "return [xa.l2p(arguments[2]), xa.l2p(arguments[3]), r.width, r.height];",
        plot, drag, t0, t1)
    ActionChains(browser.driver).move_to_element_with_offset(
        drag, int(x0 - width / 2), int(height * 0.1)).click_and_hold().move_by_offset(
        int(x1 - x0), 0).release().perform()
