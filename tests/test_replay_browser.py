"""The replay a user opens, in a real browser: headless Chromium (Debian's package) driven by
Playwright (the test extra), with software WebGL. ``make test`` installs both and sets
ACTOR_DRAKE_REQUIRE_BROWSER=1, so there this test fails rather than skips when they are
missing. Set ACTOR_DRAKE_REPLAY_SCREENSHOT=PATH to keep the frame of the first touch's
contact (the README's docs/replay.png)."""

import io
import os
import shutil

import numpy as np
import pytest

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--disable-quic"]
OBJECT_PATH = ["drake", "world", "object"]


def _browser_or_skip():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if sync_playwright is None or CHROMIUM is None:
        missing = "playwright (pip install actor-drake[test])" if sync_playwright is None else "chromium (apt)"
        if os.environ.get("ACTOR_DRAKE_REQUIRE_BROWSER") == "1":
            pytest.fail(f"the browser test needs {missing}")
        pytest.skip(f"the browser test needs {missing}")
    return sync_playwright


@pytest.fixture(scope="module", params=["dynamic", "quasi_static"])
def replay(request, tmp_path_factory):
    """The replay of either contact mode: the quasi-static one draws its probe's world and
    the same taxel and point layers."""
    from actor_drake.pipeline.config import explore_config
    from actor_drake.pipeline.explore import run_explore

    out = tmp_path_factory.mktemp("replay")
    run_explore(explore_config(object="can", strategy="uniform", actions=3, html=True, contact=request.param), out)
    return out / "replay.html"


def _image(png: bytes) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]


def test_the_replay_opens_on_the_object_and_plays_without_console_errors(replay):
    sync_playwright = _browser_or_skip()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        messages = []
        page.on("console", lambda m: messages.append((m.type, m.text)))
        page.on("pageerror", lambda error: messages.append(("error", str(error))))
        page.goto(replay.as_uri())
        page.wait_for_function("() => viewer.animator.duration > 0", timeout=60_000)
        duration = page.evaluate("() => viewer.animator.duration")
        page.evaluate("() => viewer.animator.pause()")
        # The whole playback, frame by frame: every animated path and property must bind.
        first_contact_s = None
        for t in np.arange(0.0, duration + 0.1, 0.1):
            page.evaluate(f"() => viewer.animator.seek({t})")
            if first_contact_s is None and page.evaluate(
                    "() => viewer.scene_tree.find(['drake', 'tactile_points', 'p0']).object.visible"):
                first_contact_s = t
        assert first_contact_s is not None, "no tactile point appears during the playback"
        page.evaluate(f"() => {{ viewer.animator.seek({first_contact_s}); viewer.set_dirty(); }}")
        page.wait_for_timeout(500)
        at_contact = page.screenshot()
        page.evaluate("() => { viewer.animator.seek(0.0); viewer.set_dirty(); }")
        page.wait_for_timeout(500)
        first = page.screenshot()
        page.evaluate(f"() => {{ viewer.set_property({OBJECT_PATH}, 'visible', false); viewer.set_dirty(); }}")
        page.wait_for_timeout(500)
        without_object = page.screenshot()
        browser.close()

    errors = [text for kind, text in messages if kind == "error"]
    assert not errors, errors[:5]
    frame, background = _image(first), _image(without_object)
    assert frame.std() > 0.05, "the canvas is blank"
    # The object's pixels: what changes when it is hidden. They lie in the frame's centre.
    changed = np.abs(frame - background).max(axis=2) > 0.02
    rows, cols = np.nonzero(changed)
    assert len(rows) > 500, f"the object covers only {len(rows)} pixels"
    height, width = changed.shape
    assert height / 4 < rows.mean() < 3 * height / 4 and width / 4 < cols.mean() < 3 * width / 4
    assert rows.min() > 0.1 * height and rows.max() < 0.9 * height
    screenshot = os.environ.get("ACTOR_DRAKE_REPLAY_SCREENSHOT")
    if screenshot:
        with open(screenshot, "wb") as f:
            f.write(at_contact)
