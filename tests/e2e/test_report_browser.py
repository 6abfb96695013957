"""The survey report in a real browser: headless Chromium opens ``snakemake --report`` and shows its pages.

The report is a JavaScript app (React): its content exists only once the browser has run it, and
each HTML item is shown in a frame from a ``data:`` URL.  Here a small synthetic survey
(:func:`phasemod.population.synthetic.synthetic_survey`: catalogues with a known status for every
target) goes through the workflow's real ``population`` rule (``--allowed-rules population``: the
catalogues stand in for the earlier stages), then ``snakemake --report report.html``; Chromium
(selenium, chromedriver) opens the report, clicks through its menu as a person would and checks
what is shown: the survey summary's counts by status (the survey's truth), its population figures
and detection limits as decoded images, the candidate table (one row per candidate; clicking a
header sorts it, by the numbers shown), and a candidate's page with its vetting figure, orbit fit,
corner plot and catalogue row.  The pages' links are followed in the results folder, where they
are links; inside the report a relative link from a ``data:`` page is blocked by the browser, so
there the pages name where the report's menu has the linked page, and the test follows that.

Needs Chromium and chromedriver (Debian: ``chromium``, ``chromium-driver``; ``.ci/run`` installs
them) and selenium (the test extra).  Without them the tests skip on a developer's machine, and
fail where ``PHASEMOD_REQUIRE_BROWSER=1`` (``.ci/run`` sets it when ``CI=true``).
"""

import base64
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.population.html import DATA_URL_LIMIT, REPORT_MENU
from phasemod.population.synthetic import synthetic_survey
from phasemod.tables import write_table

try:
    from selenium import webdriver
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions
    from selenium.webdriver.support.ui import WebDriverWait
except ImportError:  # a developer's machine without the test extra: the tests skip (or fail in CI)
    webdriver = None

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
#: Set to 1 by .ci/run in CI: no browser there is a failure, not a skip.
REQUIRE_BROWSER = "PHASEMOD_REQUIRE_BROWSER"
CHROMIUM = ("/usr/lib/chromium/chromium", "chromium", "chromium-browser", "chromium-headless-shell",
            "/usr/lib/chromium/chromium-headless-shell", "google-chrome")
WAIT_S = 60  # a loaded CI machine renders slowly; nothing is timed, this only bounds a hang
STATUSES = ("binary", "long_period_candidate", "not_detected", "unsuitable", "failed")


def _which(names):
    for name in names:
        found = shutil.which(name) if "/" not in name else (name if os.access(name, os.X_OK) else None)
        if found:
            return found
    return None


def browser_or_reason():
    """(chromium binary, chromedriver) to use, or (None, why not)."""
    if webdriver is None:
        return None, "selenium is not installed (pip install -e '.[test]')"
    # PHASEMOD_CHROMIUM / PHASEMOD_CHROMEDRIVER: other paths (what is not executable there counts as missing)
    env = [os.environ.get(v, "") for v in ("PHASEMOD_CHROMIUM", "PHASEMOD_CHROMEDRIVER")]
    binary = _which([env[0]] if env[0] else CHROMIUM)
    driver = _which([env[1]] if env[1] else ("chromedriver", "/usr/lib/chromium/chromedriver"))
    if binary is None or driver is None:
        return None, ("no Chromium and chromedriver (Debian: apt-get install chromium chromium-driver; "
                      f"found browser {binary}, driver {driver})")
    return (binary, driver), None


def skip_or_fail(reason: str) -> None:
    """Skip (a developer's machine without a browser), or fail where ``PHASEMOD_REQUIRE_BROWSER=1`` (CI)."""
    if os.environ.get(REQUIRE_BROWSER, "").strip() == "1":
        pytest.fail(f"{REQUIRE_BROWSER}=1 (CI) but no browser to test the report in: {reason}; see .ci/run")
    pytest.skip(reason)


def _png(path, text):
    fig = Figure(figsize=(3, 2))
    fig.add_subplot(111).set_title(text)
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=60)


def _snakemake(root, *extra):
    results = root / "results"
    cmd = [str(SNAKEMAKE), f"{results}/population/summary.parquet", "--cores", "1", "--allowed-rules", "population",
           *extra, "--configfile", str(root / "fast.yaml"), "--config", f"targets={root / 'targets.csv'}",
           f"results={results}", "batch_size=1000"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    """A synthetic survey's catalogues and figures through the population rule and ``snakemake --report``."""
    root = tmp_path_factory.mktemp("browser_report")
    results = root / "results"
    s = synthetic_survey(40, 0.6, seed=12, n_unsearched=2)
    for name, frame in (("targets", s.targets), ("candidates", s.candidates), ("completeness", s.completeness),
                        ("detection_limits", s.limits)):
        write_table(frame, results / "catalogue" / f"{name}.parquet")
    # the workflow's targets table: every target in one batch ("0000"), whose figure folders the rule reads
    pd.DataFrame({"target": s.targets["target"]}).to_csv(root / "targets.csv", index=False)
    for t in s.candidates["target"]:
        _png(results / "figures" / "vetting" / "0000" / f"{t}_vetting.png", f"{t} vetting")
        _png(results / "figures" / "orbits" / "0000" / f"{t}_orbit.png", f"{t} orbit")
    (results / "chains" / "0000").mkdir(parents=True)
    _png(results / "figures" / "survey_limits.png", "survey limits")
    (root / "fast.yaml").write_text("population:\n  n_draws: 30\n  n_sub: 3\n  n_cosi: 8\n")
    _snakemake(root)
    _snakemake(root, "--report", str(root / "report.html"))
    return s, results, root / "report.html"


@pytest.fixture(scope="module")
def driver():
    """A headless Chromium, quit afterwards."""
    found, reason = browser_or_reason()
    if found is None:
        skip_or_fail(reason)
    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1400,1000"):  # --no-sandbox: CI runs as root
        options.add_argument(arg)
    options.binary_location = found[0]
    try:
        browser = webdriver.Chrome(options=options, service=Service(found[1]))
    except Exception as err:  # a browser that does not start is a missing browser
        skip_or_fail(f"Chromium did not start: {err}")
    # a loaded machine loads the report slowly: bound only a hang (selenium's 120 s would fail a slow load)
    browser.command_executor.client_config.timeout = 10 * WAIT_S
    browser.set_page_load_timeout(10 * WAIT_S)
    try:
        yield browser
    finally:
        browser.quit()


def _wait(browser, condition, what):
    try:
        return WebDriverWait(browser, WAIT_S).until(condition)
    except TimeoutException:
        pytest.fail(f"the browser did not show {what} within {WAIT_S} s")


def open_report_item(browser, report, menu_path):
    """Open the report, click through its menu (``Results -> category -> file``), show the item; switch to its frame."""
    heading, category, name = [p.strip() for p in menu_path.split("\u2192")]
    browser.switch_to.default_content()
    browser.get(report.as_uri())
    # the app has rendered once its menu shows the category (nothing of it is in the HTML as written)
    item = _wait(browser, expected_conditions.element_to_be_clickable(
        (By.XPATH, f"//nav//span[normalize-space(text())='{category}']")), f"the menu entry {category!r}")
    assert heading.upper() in browser.find_element(By.TAG_NAME, "nav").text.upper()
    item.click()
    rows = _wait(browser, lambda b: [r for r in b.find_elements(By.CSS_SELECTOR, "nav table tbody tr")
                                     if r.find_elements(By.TAG_NAME, "td")], f"the files of {category!r}")
    row = [r for r in rows if r.find_element(By.TAG_NAME, "td").text.strip().split("/")[-1] == name]
    assert len(row) == 1, (name, [r.text for r in rows])
    row[0].find_element(By.CSS_SELECTOR, "a[iconname=eye]").click()
    _wait(browser, expected_conditions.frame_to_be_available_and_switch_to_it((By.TAG_NAME, "iframe")),
          f"the frame of {name}")
    _wait(browser, lambda b: b.execute_script("return document.readyState") == "complete"
          and b.find_elements(By.TAG_NAME, "h1"), f"the page {name}")
    assert not browser.current_url.startswith("about:blank"), f"{name}: the browser blocked the page"


def page_title(browser):
    """The title of the page shown (in the report: the frame's, not the report's)."""
    return browser.execute_script("return document.title")


def shown_images(browser):
    """{alt text: natural width} of the page's images that the browser decoded and shows."""
    images = browser.find_elements(By.TAG_NAME, "img")
    shown = {}
    for img in images:
        width = browser.execute_script("return arguments[0].complete ? arguments[0].naturalWidth : 0", img)
        assert width > 0 and img.is_displayed() and img.size["width"] > 0, img.get_attribute("alt")
        shown[img.get_attribute("alt")] = width
    return shown


def table_rows(browser, table_id):
    """The shown text of each cell of the table's body rows."""
    table = browser.find_element(By.ID, table_id)
    assert table.is_displayed()
    return [[td.text for td in tr.find_elements(By.TAG_NAME, "td")] for tr in table.find_elements(By.CSS_SELECTOR, "tbody tr")]


def report_note(browser):
    """The page's shown note of where the report's menu has the pages it links to."""
    notes = [n.text for n in browser.find_elements(By.CSS_SELECTOR, ".report-note") if n.is_displayed()]
    assert len(notes) == 1, notes
    return notes[0]


def no_script_errors(browser):
    errors = [entry for entry in browser.get_log("browser") if entry["level"] == "SEVERE"]
    assert not errors, errors


def test_the_report_shows_the_summary_with_counts_by_status_and_every_figure(driver, survey):
    s, _, report = survey
    open_report_item(driver, report, REPORT_MENU["summary"])
    assert page_title(driver) == "phasemod survey summary"
    counts = {r[0]: int(r[1]) for r in table_rows(driver, "status")}
    truth = s.targets["status"].value_counts()
    assert counts["targets"] == len(s.targets) == 42
    for status in STATUSES:
        assert counts[status] == int(truth.get(status, 0)), status
    images = shown_images(driver)
    assert len(images) == 6, list(images)
    for caption in ("against orbital period", "against companion mass", "e-P diagram", "mass functions",
                    "mass ratios", "detection limits of the whole sample"):
        assert sum(caption in alt for alt in images) == 1, caption
    # inside the report the link to the candidate table cannot be followed: the page says where it is instead
    assert not driver.find_elements(By.CSS_SELECTOR, "a[href]")
    assert REPORT_MENU["candidates"] in report_note(driver)
    no_script_errors(driver)


def test_the_candidate_table_lists_every_candidate_and_sorts_by_a_clicked_header(driver, survey):
    s, results, report = survey
    open_report_item(driver, report, REPORT_MENU["candidates"])
    header = [th.text for th in driver.find_elements(By.CSS_SELECTOR, "#candidates thead th")]
    col = header.index("porb")
    rows = table_rows(driver, "candidates")
    assert sorted(r[0] for r in rows) == sorted(s.candidates["target"]) and len(rows) == 9
    before = [float(r[col]) for r in rows]
    assert before != sorted(before)  # else a sort could not be seen
    driver.find_element(By.XPATH, "//table[@id='candidates']//th[normalize-space(text())='porb']").click()
    rows = table_rows(driver, "candidates")
    shown = [float(r[col]) for r in rows]
    assert shown == sorted(before)
    systems = pd.read_parquet(results / "population" / "systems.parquet")
    assert [r[0] for r in rows] == list(systems.sort_values("porb")["target"])  # rows move whole
    driver.find_element(By.XPATH, "//table[@id='candidates']//th[normalize-space(text())='porb']").click()
    assert [float(r[col]) for r in table_rows(driver, "candidates")] == sorted(before, reverse=True)
    # a target's page: its name, not a dead link, and the note says where the menu has it
    assert not driver.find_elements(By.CSS_SELECTOR, "#candidates a[href]")
    assert REPORT_MENU["candidate"].format("{target}") in report_note(driver)
    no_script_errors(driver)


def test_a_candidate_page_shows_its_figures_and_its_catalogue_row(driver, survey):
    s, _, report = survey
    row = s.candidates.sort_values("porb").iloc[-1]
    open_report_item(driver, report, REPORT_MENU["candidate"].format(row["target"]))
    assert driver.find_element(By.TAG_NAME, "h1").text == row["target"]
    images = shown_images(driver)
    assert [alt.split(":")[0].split(" ")[0] for alt in images] == ["vetting", "orbit", "posterior"]
    catalogue = {r[0]: r[1] for r in table_rows(driver, "catalogue")}
    assert set(catalogue) == set(s.candidates.columns)
    for name in ("porb", "asini", "e"):
        assert float(catalogue[name]) == pytest.approx(row[name], rel=1e-3, abs=1e-4), name
    assert catalogue["target"] == row["target"]
    assert REPORT_MENU["candidates"] in report_note(driver)
    no_script_errors(driver)


def test_in_the_results_folder_the_pages_link_to_each_other(driver, survey):
    s, results, _ = survey
    driver.switch_to.default_content()
    driver.get((results / "population" / "summary.html").as_uri())
    assert not [n for n in driver.find_elements(By.CSS_SELECTOR, ".report-note") if n.is_displayed()]
    driver.find_element(By.ID, "candidates_link").click()
    _wait(driver, lambda b: page_title(b) == "phasemod candidates", "the candidate table from the summary's link")
    target = sorted(s.candidates["target"])[0]
    driver.find_element(By.LINK_TEXT, target).click()
    _wait(driver, lambda b: page_title(b) == target, f"{target}'s page from the candidate table")
    assert len(shown_images(driver)) == 3
    driver.find_element(By.ID, "back").click()
    _wait(driver, lambda b: page_title(b) == "phasemod candidates", "the candidate table from the page's back link")
    no_script_errors(driver)


def test_chromium_blocks_a_data_page_over_the_limit_the_pages_warn_of(driver, tmp_path):
    """:data:`DATA_URL_LIMIT` is this browser's: a frame's ``data:`` page just under it shows, just over it is blank."""
    shown = {}
    for excess in (-64, 64):
        n = (DATA_URL_LIMIT + excess - len("data:text/html;base64,")) // 4 * 3
        body = "<p id='x'>shown</p><!--" + "a" * (n - 40) + "-->"
        body += " " * (n - len(body))
        uri = "data:text/html;base64," + base64.b64encode(body.encode()).decode()
        (tmp_path / "frame.html").write_text(f"<iframe id='f'></iframe><script>document.getElementById('f').src = "
                                             f"{uri!r};</script>")
        driver.switch_to.default_content()
        driver.get((tmp_path / "frame.html").as_uri())
        driver.switch_to.frame(driver.find_element(By.ID, "f"))
        # the frame starts as about:blank; blocked, it becomes about:blank#blocked
        _wait(driver, lambda b: b.execute_script("return location.href !== 'about:blank' && "
                                                 "document.readyState === 'complete'"), "the frame's page")
        shown[excess] = bool(driver.find_elements(By.ID, "x"))
    assert shown == {-64: True, 64: False}
