#!/usr/bin/env python3
"""The live panel in a real browser (docs/panel.md): headless Chromium opens the page that
`papilio run` serves with the simulated sculpture in real time and checks that the 3D view draws
(a screenshot of its canvas is not blank), that the angles update, that the speed slider changes
the trace from the tick the server named on, that a joint's gain slider stands that joint still
while the others fly, and that the e-stop button latches the e-stop on the
page and in the trace. With PAPILIO_PANEL_SCREENSHOT=FILE it saves the page as FILE (the README's
picture).
    browser_test.py SOURCE_DIR PAPILIO"""
import csv
import os
import signal
import sys
import tempfile
import time

from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from panel_browser import Run, browser, png_variance, sim_config, wait_for  # noqa: E402


# The default [safety] preview_s, 0.4 s, in ticks of the sim config's 100 Hz loop.
PREVIEW_TICKS = 40


def main(src, papilio):
    tmp = tempfile.mkdtemp(prefix="papilio-panel-")
    cfg, trace = os.path.join(tmp, "panel.toml"), os.path.join(tmp, "trace.csv")
    with open(cfg, "w") as f:
        f.write(sim_config(src, '[panel]\nlisten = "127.0.0.1:0"\n'))
    # Real time: the page sees the flight as a visitor would, until the test is done with it and
    # ends the run as Ctrl-C does (it parks, or stays in e-stop, and prints its summary).
    driver = browser()  # first: Chromium may take seconds to start on a loaded machine
    run = Run([papilio, "run", "--config", cfg, "--trace", trace, "-q"])
    try:
        driver.get(run.url)
        wait_for(driver, "window.papilio && window.papilio.samples > 20 && window.papilio.state === 'running'",
                 what="the page to show the butterfly running")
        # The angles update: the numbers under the view change, and the ticks they come from rise.
        first = driver.find_element(By.ID, "angles-text").text
        tick0 = driver.execute_script("return window.papilio.lastTick")
        time.sleep(0.4)
        assert driver.find_element(By.ID, "angles-text").text != first, "the angles did not change"
        assert driver.execute_script("return window.papilio.lastTick") > tick0, "no newer samples"
        assert driver.find_element(By.ID, "state").text.lower() == "running"
        # The 3D view draws: its canvas, as the browser composited it, is no single colour.
        variance, levels, orange = png_variance(driver.find_element(By.ID, "view").screenshot_as_png)
        assert variance > 5 and levels > 10, "the 3D view looks blank: variance %.1f, %d grey levels" % (
            variance, levels)
        assert orange > 30, "the 3D view shows no wings: %d orange pixels" % orange
        # A phone next to the sculpture: nothing wider than its screen.
        shot = os.environ.get("PAPILIO_PANEL_SCREENSHOT")
        if shot:
            driver.save_screenshot(shot)
        # The left fore-wing's gain to 0 (its slider's Home key): that joint eases to its rest while
        # the others fly on.
        gains = driver.find_elements(By.CSS_SELECTOR, "#gains input")
        names = driver.execute_script("return window.papilio.info.joints.map((j) => j.name)")
        gains[names.index("left_fore_flap")].send_keys(Keys.HOME)
        gain_result = wait_for(driver, "window.papilio.lastResult && window.papilio.lastResult.gain && "
                                       "window.papilio.lastResult.gain.left_fore_flap === 0 && window.papilio.lastResult",
                               what="the gain's set to be answered")
        gain_tick = gain_result["after_tick"]
        wait_for(driver, "window.papilio.lastTick > %d" % (gain_tick + 150), what="1.5 s of flight with the gain at 0")
        # The speed slider to 0 (its Home key, as a person would): the server names the tick after
        # which it holds.
        slider = driver.find_element(By.ID, "speed")
        slider.send_keys(Keys.HOME)
        result = wait_for(driver, "window.papilio.lastResult && window.papilio.lastResult.speed === 0 && "
                                  "window.papilio.lastResult", what="the speed's set to be answered")
        after_tick = result["after_tick"]
        assert result["drive"] == "manual"
        assert driver.find_element(By.ID, "speed-out").text == "0.00"
        # A second of the slowed flight in the trace before the e-stop, after the preview: the
        # trace's flight columns are the model's as the servos perform it, [safety] preview_s
        # (0.4 s, the default) after the model flew it.
        wait_for(driver, "window.papilio.lastTick > %d" % (after_tick + 100 + PREVIEW_TICKS),
                 what="a second more of flight")
        # The e-stop: latched on the page (and it stays latched: nothing on the page resets it).
        driver.find_element(By.ID, "estop").click()
        wait_for(driver, "window.papilio.lastResult && window.papilio.lastResult.estop", what="the e-stop to be answered")
        wait_for(driver, "document.getElementById('state').classList.contains('estop')", timeout=20,
                 what="the e-stop to latch")
        assert "E-STOP" in driver.find_element(By.ID, "state").text
        time.sleep(0.5)
        assert driver.execute_script("return window.papilio.state") == "estop"
        # On a phone's screen the page fits its width.
        driver.set_window_size(390, 844)
        time.sleep(0.3)
        overflow = driver.execute_script("return document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, "the page is %d px wider than a phone's screen" % overflow
    except AssertionError:
        run.proc.send_signal(signal.SIGINT)
        code, log = run.wait()
        print("papilio run said:\n" + log[-1500:], file=sys.stderr)
        print("the page's last sample: %s" % driver.execute_script("return JSON.stringify(window.papilio.lastSample)"),
              file=sys.stderr)
        raise
    finally:
        driver.quit()
        if run.proc.poll() is None:
            run.proc.send_signal(signal.SIGINT)
    code, log = run.wait()
    run.kill()
    assert code == 0, "papilio run exited %d:\n%s" % (code, log)
    assert "e-stops 1" in log, log
    assert "1 software e-stops" in log, log

    rows = list(csv.DictReader(open(trace)))
    period = float(rows[1]["t_s"]) - float(rows[0]["t_s"])
    tick = lambda r: round(float(r["t_s"]) / period)  # noqa: E731
    before = [float(r["flap_hz"]) for r in rows if after_tick - 30 <= tick(r) <= after_tick and r["state"] == "running"]
    assert before and sum(before) / len(before) > 3, "the butterfly was not flapping before the slider moved"
    # The slider's speed 0 takes hold at the next tick: within a stroke update the flapping slows by a
    # quarter (the model's sliding window of strokes brings the rest over a second or two), and
    # it keeps falling. Nothing of it before the tick the server named.
    drop = next((tick(r) for r in rows if tick(r) > after_tick and float(r["flap_hz"]) < 0.75 * sum(before) / len(before)),
                None)
    assert drop is not None, "the trace's flapping did not slow after the speed slider went to 0"
    assert drop - after_tick <= 100 + PREVIEW_TICKS, (
        "the flapping slowed %d ticks after the slider, not at the next ticks (and the preview's %d)" %
        (drop - after_tick, PREVIEW_TICKS))
    # Gain 0 on the left fore-wing: from half a second after its tick to the speed's, it stands
    # still while the right one flaps (the limits held: the guard's clips are in the summary).
    span = [r for r in rows if gain_tick + 60 <= tick(r) <= after_tick]
    assert len(span) > 50, "too little flight between the gain and the speed: %d rows" % len(span)
    left = [float(r["left_fore_flap_cmd_deg"]) for r in span]
    right = [float(r["right_fore_flap_cmd_deg"]) for r in span]
    assert max(left) - min(left) < 1.0, "gain 0 still moves left_fore_flap over %.1f°" % (max(left) - min(left))
    assert max(right) - min(right) > 10.0, "right_fore_flap stopped flapping too"
    states = [r["state"] for r in rows]
    assert "e-stop" in states, "the trace never shows the e-stop"
    first_estop = states.index("e-stop")
    assert all(s == "e-stop" for s in states[first_estop:]), "the e-stop did not stay latched in the trace"
    assert tick(rows[first_estop]) > drop, "the e-stop came before the slider's effect"
    print("panel browser test: canvas variance %.0f (%d grey levels, %d of the wings' orange); gain 0 from tick %d stood left_fore_flap "
          "still; speed 0 from tick %d slowed the flapping by tick %d; e-stop latched at t = %s s" % (
              variance, levels, orange, gain_tick, after_tick, drop, rows[first_estop]["t_s"]))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1], sys.argv[2]))
    except AssertionError as e:
        print("panel browser test: FAILED: %s" % e, file=sys.stderr)
        sys.exit(1)
