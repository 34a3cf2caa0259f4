"""What the panel's browser tests share: a papilio run with the panel, headless Chromium through
Debian's chromedriver and python3-selenium, the page's state, and a PNG's pixels."""
import os
import re
import subprocess
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service


def sim_config(src, extra):
    """config/sim.toml with `extra` appended, its calibration file beside the source's."""
    text = open(os.path.join(src, "config", "sim.toml")).read()
    cal = os.path.join(src, "config", "sim.calibration.toml")
    text = text.replace('calibration_file = "sim.calibration.toml"', 'calibration_file = "%s"' % cal)
    # A test shares its machine with Chromium and whatever else runs: a wake-up a second late is
    # the machine's, not the panel's (the default 0.1 s would end the run with "loop stalled").
    text = text.replace("[safety]\n", "[safety]\nstall_s = 1.0\n", 1)
    return text + "\n" + extra


class Run:
    """`papilio run` in the background, its banner read for the panel's URL."""

    def __init__(self, argv, timeout=20):
        self.out = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)
        self.proc = subprocess.Popen(argv, stdout=self.out, stderr=subprocess.STDOUT, text=True)
        end = time.time() + timeout
        self.url = None
        while time.time() < end and self.url is None:
            if self.proc.poll() is not None:
                raise RuntimeError("papilio run ended before its panel was up:\n" + self.log())
            m = re.search(r"panel +(http://\S+/)", self.log())
            if m:
                self.url = m.group(1)
            time.sleep(0.05)
        if self.url is None:
            raise RuntimeError("no panel URL in papilio run's banner:\n" + self.log())

    def log(self):
        with open(self.out.name) as f:
            return f.read()

    def wait(self, timeout=30):
        code = self.proc.wait(timeout)
        return code, self.log()

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        os.unlink(self.out.name)


def browser(width=1000, height=900):
    """Headless Chromium; WebGL through SwiftShader (no GPU here)."""
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
              "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--window-size=%d,%d" % (width, height),
              "--hide-scrollbars", "--force-device-scale-factor=1", "--no-first-run", "--disable-extensions",
              ):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


def wait_for(driver, script, timeout=30, what="the page"):
    """Polls `script` (a JS expression) until it is truthy; returns its value."""
    end = time.time() + timeout
    while time.time() < end:
        v = driver.execute_script("return " + script)
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError("timed out waiting for %s: %s; the page says: %s" % (
        what, script, driver.execute_script("return document.getElementById('conn').textContent")))


def png_variance(png_bytes):
    """The variance of a screenshot's grey levels (a blank, one-colour picture gives 0), its count
    of grey levels, and its pixels of the wings' orange (the page draws them 0xff8c1a and 0xe06a00,
    lit): the butterfly itself, not only the floor's grid."""
    import io

    from PIL import Image
    im = Image.open(io.BytesIO(png_bytes)).convert("RGB")
    rgb = list(im.getdata())
    grey = [(r * 299 + g * 587 + b * 114) // 1000 for r, g, b in rgb]
    mean = sum(grey) / len(grey)
    orange = sum(1 for r, g, b in rgb if r > 150 and 40 < g < 0.8 * r and b < 0.5 * g)
    return sum((p - mean) ** 2 for p in grey) / len(grey), len(set(grey)), orange
