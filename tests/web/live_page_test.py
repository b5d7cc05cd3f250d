#!/usr/bin/python3
"""crushd's live page in a real headless Chromium (Debian's chromium, chromium-driver and
python3-selenium).

Starts `crushd serve --http-listen 127.0.0.1:0` on a fresh SQLite file, opens `/`, submits the
quick single-grain study with the crush CLI and checks, as a person would see it:
- the page loads (the empty list), and at the end the list shows the study finished;
- the study page's force plot gains points while the study runs;
- at the end it shows the final state: SUCCEEDED, every loading sample the API has, and one
  PSD curve per snapshot target;
- with --token-file, the page asks for the token and then reads the server with it.
Screenshots are left in WORK_DIR (live_page_list.png, live_page_running.png,
live_page_final.png) to look at.

Skips (exit 77) only when Chromium, its driver or Selenium is not installed.

usage: live_page_test.py CRUSHD CRUSH SCENE WORK_DIR
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import unittest
import urllib.error
import urllib.request

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
from crushd_server import CrushdServer  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
SKIP = 77  # ctest's SKIP_RETURN_CODE for this test
REALIZATIONS = 2
# The quick single grain at half its plate speed: each job runs about 3 s (idle machine) to 9 s
# (loaded), long enough to see the plot grow between two looks.
SLOWER = ["--set", "loading.displacementRate=0.005"]
TEST_DEADLINE_S = 100  # the whole test, whatever hangs (ctest's TIMEOUT is 150 s)


def missing_browser():
    if not os.access(CHROMIUM, os.X_OK):
        return f"{CHROMIUM} is not installed (Debian package chromium)"
    if not os.access(CHROMEDRIVER, os.X_OK):
        return f"{CHROMEDRIVER} is not installed (Debian package chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (Debian package python3-selenium)"
    return None


def new_browser(download_dir):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ["--headless=new", "--no-sandbox", "--disable-gpu",
                     "--disable-dev-shm-usage", "--window-size=1400,1250",
                     "--no-first-run", "--no-default-browser-check",
                     f"--user-data-dir={download_dir}"]:
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(20)
    driver.set_script_timeout(20)
    return driver


def wait_for(description, condition, timeout=30.0, interval=0.1):
    """Polls condition() until it returns a true value, which is returned."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {description}")
        time.sleep(interval)


def load_json(path):
    with open(path) as f:
        return json.load(f)


def get_json(url, token=None):
    request = urllib.request.Request(url)
    if token:
        request.add_header("Authorization", "Bearer " + token)
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.load(response)


class LivePageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.crushd, cls.crush, cls.scene, cls.work = sys.argv[1:5]
        shutil.rmtree(cls.work, ignore_errors=True)
        os.makedirs(cls.work)
        cls.driver = new_browser(os.path.join(cls.work, "chromium-profile"))

    @classmethod
    def tearDownClass(cls):
        cls.driver.quit()

    def text(self, element_id):
        return self.driver.find_element("id", element_id).text

    def attribute(self, element_id, name):
        return self.driver.find_element("id", element_id).get_attribute(name)

    def submit(self, server):
        result = subprocess.run(
            [self.crush, "--server", server.grpc_address, "submit", self.scene,
             "--realizations", str(REALIZATIONS)] + SLOWER,
            check=True, capture_output=True, text=True, timeout=20)
        return result.stdout.strip().splitlines()[-1]

    def test_study_page_follows_a_running_study_to_its_end(self):
        with CrushdServer(self.crushd, os.path.join(self.work, "server")) as server:
            driver = self.driver
            started = time.monotonic()
            driver.get(server.http_url + "/")
            wait_for("the empty list", lambda: driver.find_element("id", "no-studies")
                     .is_displayed())
            self.assertEqual(driver.title, "crush")

            study = self.submit(server)
            self.assertRegex(study, r"^studies/[0-9a-f]+$")
            # Straight to the study (the list is checked at the end): on an idle machine the
            # study runs only a few seconds, and the list refreshes every 3 s.
            driver.get(server.http_url + "/#/" + study)
            wait_for("the study page", lambda: self.text("study-title") == study)

            # Live: the plot grows while the study is still running.
            def points():
                return int(self.attribute("force-plot", "data-points") or 0)

            first = wait_for("the first loading samples", points, timeout=30)
            self.assertNotEqual(self.text("study-state"), "SUCCEEDED",
                                "the study ended before the page saw it run: make it slower")
            wait_for("more points", lambda: points() > first, timeout=15)
            second = points()
            driver.save_screenshot(os.path.join(self.work, "live_page_running.png"))
            running_state = self.text("study-state")
            print(f"live: {first} then {second} points while the study was {running_state}, "
                  f"{time.monotonic() - started:.1f} s after the page opened")

            # The end: the final state, every sample the API has, one PSD curve per target.
            wait_for("the end of the stream",
                     lambda: driver.find_element("tag name", "body")
                     .get_attribute("data-study-finished") == "true", timeout=60)
            wait_for("SUCCEEDED", lambda: self.text("study-state") == "SUCCEEDED", timeout=5)
            base = server.http_url + "/v1/" + study
            expected_points = 0
            for job in get_json(base + "/jobs")["jobs"]:
                samples = get_json(server.http_url + "/v1/" + job["name"] + "/series")["samples"]
                expected_points += sum(1 for s in samples if "plateDisplacement" in s)
                self.assertEqual(job["state"], "SUCCEEDED")
            self.assertGreater(expected_points, second)
            wait_for("every sample drawn", lambda: points() == expected_points, timeout=5)
            self.assertEqual(int(self.attribute("area-plot", "data-points")), expected_points)
            targets = load_json(self.scene)["outputs"]["psdHeights"]
            wait_for("a PSD curve per target",
                     lambda: self.attribute("psd-plot", "data-curves") == str(len(targets)),
                     timeout=10)
            states = [row.text for row in
                      driver.find_elements("css selector", "#jobs tbody td:nth-child(3)")]
            self.assertEqual(states, ["SUCCEEDED"] * REALIZATIONS)
            self.assertIn(f"{REALIZATIONS} of {REALIZATIONS} jobs finished",
                          self.text("study-summary"))
            self.assertTrue(self.attribute("error", "hidden"), self.text("error"))
            driver.save_screenshot(os.path.join(self.work, "live_page_final.png"))
            print(f"final: {expected_points} points, {len(targets)} PSD curves, "
                  f"{time.monotonic() - started:.1f} s after the page opened")

            # Back to the list, which shows the study finished.
            driver.find_element("link text", "← all studies").click()
            row = wait_for("the study in the list",
                           lambda: driver.find_elements("css selector", "#studies tbody tr"))
            cells = [cell.text for cell in row[0].find_elements("tag name", "td")]
            self.assertEqual(cells[0], study.split("/")[1])
            self.assertEqual(cells[2:4], ["SUCCEEDED", f"{REALIZATIONS} / {REALIZATIONS}"])
            driver.save_screenshot(os.path.join(self.work, "live_page_list.png"))

    def test_with_a_token_the_page_asks_for_it_and_uses_it(self):
        token = "page-test-token-1234"
        with CrushdServer(self.crushd, os.path.join(self.work, "token-server"),
                          token=token) as server:
            # The page itself needs no token; the data does.
            with self.assertRaises(urllib.error.HTTPError) as refused:
                get_json(server.http_url + "/v1/studies")
            self.assertEqual(refused.exception.code, 401)
            driver = self.driver
            driver.get(server.http_url + "/")
            driver.execute_script("sessionStorage.clear()")
            driver.refresh()
            wait_for("the token form",
                     lambda: driver.find_element("id", "token-form").is_displayed())
            driver.find_element("id", "token-input").send_keys("wrong-token\n")
            wait_for("the refusal", lambda: "refused" in self.text("connection"), timeout=10)
            driver.find_element("id", "token-input").send_keys(token)
            driver.find_element("css selector", "#token-form button").click()
            wait_for("the list read with the token",
                     lambda: driver.find_element("id", "no-studies").is_displayed(), timeout=10)
            self.assertEqual(self.text("connection"), "connected")
            self.assertEqual(driver.execute_script(
                "return sessionStorage.getItem('crush.token')"), token)


def main():
    why = missing_browser()
    if why:
        print(f"SKIP: the live page test needs a headless Chromium: {why}")
        return SKIP
    # Nothing may hang: past the deadline the process group is killed (the browser included).
    signal.signal(signal.SIGALRM, lambda *_: os.killpg(0, signal.SIGKILL))
    signal.alarm(TEST_DEADLINE_S)
    result = unittest.main(argv=[sys.argv[0]], exit=False, verbosity=2).result
    return 0 if result.wasSuccessful() else 1


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    if os.getpgrp() != os.getpid():
        os.setpgrp()  # a group of our own, for the deadline's killpg
    sys.exit(main())
