"""The browser panel in headless Chromium against serve on the simulator.

Controls are found by their accessible names, as a screen reader finds them; what the
page shows is checked against serve's own API, and what it does against the simulated
servos' positions.
"""

from __future__ import annotations

import io
import itertools
import math
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.gimbalctl.panel_browser import Link, Serve, browser_missing, chromium, wait_for

pytestmark = pytest.mark.skipif(bool(browser_missing()), reason=browser_missing() or "")

CONTROLS = "button, input, select, textarea, [role=slider], [role=img]"


@pytest.fixture(scope="module")
def serve(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Serve]:
    server = Serve(tmp_path_factory.mktemp("panel"))
    yield server
    server.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with chromium() as driver:
        yield driver


def open_panel(driver: Any, url: str, fragment: str = "") -> Any:
    """Load the panel and wait until it is connected and showing a status."""
    driver.get(f"{url}/{fragment}")
    wait_for(lambda: driver.find_element("id", "link").text == "connected", "the stream")
    wait_for(lambda: driver.find_element("id", "joints").text != "–", "the first status")
    return driver


@pytest.fixture
def page(serve: Serve, browser: Any) -> Any:
    serve.move(joints=[0, 0, 0])
    return open_panel(browser, serve.url)


def control(driver: Any, name: str) -> Any:
    """The control whose accessible name is ``name``, compared as the accessibility tree
    gives names (trimmed, runs of whitespace as one space: browsers differ there)."""
    found = [e for e in driver.find_elements("css selector", CONTROLS)
             if " ".join(e.accessible_name.split()) == name]
    assert len(found) == 1, f"{len(found)} controls named {name!r}"
    return found[0]


def shown_numbers(driver: Any, element_id: str) -> list[float]:
    text = driver.find_element("id", element_id).text
    return [float(v) for v in text.replace("°", " ").replace(",", " ").split()
            if v.lstrip("-").replace(".", "").isdigit()]


def near(a: list[float], b: list[float], tolerance: float) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= tolerance


def test_the_page_loads_clean_and_shows_what_the_api_reports(serve: Serve, page: Any) -> None:
    serve.move(euler=[35, -25, 10])
    serve.still()

    def shows_the_record() -> dict[str, Any] | None:
        record = serve.status()
        shown = (near(shown_numbers(page, "quaternion"), record["quaternion"], 1e-4)
                 and near(shown_numbers(page, "euler"), record["euler_deg"], 0.01)
                 and near(shown_numbers(page, "joints"), list(record["joints_deg"].values()),
                          0.01))
        return record if shown else None

    record = wait_for(shows_the_record, "the page to show /api/status")
    assert near(record["euler_deg"], [35, -25, 10], 0.2)
    assert page.find_element("id", "sequence").text == record["sequence"]
    assert page.find_element("id", "name").text == record["name"] != ""  # the rig's name
    lock = float(page.find_element("id", "lock").get_attribute("value"))
    assert lock == pytest.approx(record["lock_distance_deg"], abs=0.01)
    assert page.find_element("id", "lock-warning").is_displayed() is False
    pointing = record["pointing_deg"]
    assert near(shown_numbers(page, "pointing"), [pointing["azimuth"], pointing["elevation"]],
                0.01)
    assert page.find_element("id", "residual-row").is_displayed() is False  # it can roll
    assert page.find_element("id", "lock-name").text == "gimbal lock"
    assert page.find_element("id", "stabilise-axes").text == ", ".join(
        f"{axis} {mode}" for axis, mode in record["stabilise_axes"].items())
    rows = page.execute_script(  # in one go: the rows are redrawn at every status
        "return [...document.querySelectorAll('#servo-rows tr')].map(r => r.innerText)")
    assert [r.split()[:2] for r in rows] == [[str(s["servo_id"]), s["axis"]]
                                             for s in record["servos"]]
    for row, servo in zip(rows, record["servos"], strict=True):
        assert f"{servo['voltage_v']:.1f} V" in row and f"{servo['temperature_c']:.0f} °C" in row
    assert [e for e in page.get_log("browser") if e["level"] in ("SEVERE", "WARNING")] == []
    fetched = page.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)")
    assert any(name.endswith("uPlot.iife.min.js") for name in fetched)
    assert [name for name in fetched if not name.startswith(serve.url + "/")] == []


def test_the_lock_gauge_warns_near_the_lock(serve: Serve, page: Any) -> None:
    serve.move(joints=[0, 84, 0])
    warning = page.find_element("id", "lock-warning")
    wait_for(warning.is_displayed, "the lock warning")
    lock = serve.status()["lock_distance_deg"]
    assert 5 < lock < 7
    wait_for(lambda: f"near gimbal lock: {lock:.1f}° away" in warning.text, "the distance")
    serve.move(joints=[0, 30, 0])
    wait_for(lambda: not warning.is_displayed(), "the warning to clear")


def test_every_control_has_an_accessible_name(page: Any) -> None:
    controls = page.find_elements("css selector", CONTROLS)
    assert len(controls) >= 14
    unnamed = [e.get_attribute("outerHTML")[:80] for e in controls if not e.accessible_name]
    assert unnamed == []


def test_no_label_ends_its_text_in_whitespace_before_its_control() -> None:
    """A space between a label's words and its input becomes part of the input's name in
    some browsers: the page keeps that space in the style sheet instead."""
    html = (Path(__file__).parents[2] / "gimbalctl/serve/static/index.html").read_text()
    stray = re.findall(r"<label[^>]*>[^<]*\s<(?:input|select|textarea)", html)
    assert stray == []


def test_home_and_torque_buttons(serve: Serve, page: Any) -> None:
    serve.move(joints=[30, -20, 15])
    control(page, "Home").click()
    wait_for(lambda: near(serve.joints(), [0, 0, 0], 0.3), "the gimbal to go home")
    control(page, "Torque off").click()
    wait_for(lambda: not any(s["torque_on"] for s in serve.status()["servos"]), "torque off")
    control(page, "Torque on").click()
    wait_for(lambda: all(s["torque_on"] for s in serve.status()["servos"]), "torque on")


def test_stabilise_buttons_and_what_the_stabiliser_does(serve: Serve, page: Any) -> None:
    control(page, "Stabilise off").click()
    wait_for(lambda: serve.status()["stabilise"] == "off", "stabilising off")
    wait_for(lambda: page.find_element("id", "stabilise").text == "off", "the panel to say so")
    control(page, "Stabilise on").click()
    wait_for(lambda: serve.status()["stabilise"] == "waiting", "stabilising on, no feed yet")
    wait_for(lambda: page.find_element("id", "stabilise").text == "waiting", "the panel")
    assert page.find_element("id", "earth").text == "–"  # no attitude of the base yet


def _from_euler_zyx(yaw: float, pitch: float, roll: float) -> list[float]:
    cy, sy = math.cos(math.radians(yaw) / 2), math.sin(math.radians(yaw) / 2)
    cp, sp = math.cos(math.radians(pitch) / 2), math.sin(math.radians(pitch) / 2)
    cr, sr = math.cos(math.radians(roll) / 2), math.sin(math.radians(roll) / 2)
    return [cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr]


@pytest.mark.parametrize(("field", "button", "text", "joints"), [
    ("Euler (°)", "Go to Euler", "40, -20, 5", [40, -20, 5]),
    ("quaternion", "Go to quaternion", ", ".join(f"{v:.6f}" for v in _from_euler_zyx(-30, 15, 0)),
     [-30, 15, 0]),
    ("look at (x, y, z)", "Look at", "1, 1, 0", [45, 0, 0]),
])
def test_a_goto_field_moves_the_gimbal_and_shows_the_plan(
        serve: Serve, page: Any, field: str, button: str, text: str, joints: list[float]) -> None:
    box = control(page, field)
    box.clear()
    box.send_keys(text)
    control(page, button).click()
    plan = page.find_element("id", "plan")
    wait_for(lambda: plan.text.endswith("path"), "the plan")
    seconds = float(plan.text.split()[0])
    assert 0 < seconds < 5
    assert near(serve.still(), joints, 0.2)


def test_bad_input_is_refused_in_the_apis_words_and_nothing_moves(serve: Serve,
                                                                  page: Any) -> None:
    box = control(page, "Euler (°)")
    box.clear()
    box.send_keys("0, 0, 0")  # where it is: a plan of no time, and nothing moves
    control(page, "Go to Euler").click()
    plan = page.find_element("id", "plan")
    wait_for(lambda: plan.text.endswith("path"), "the plan")
    box.clear()
    box.send_keys("40, x, 0")
    control(page, "Go to Euler").click()
    error = page.find_element("id", "error")
    wait_for(error.is_displayed, "the error line")
    code, answer = serve.call("goto", {"euler": [40, "x", 0]})
    assert code == 400
    assert error.text == f"gimbalctl: error: {answer['error']}"
    assert plan.text == "–"  # the refused target planned nothing: no old plan beside it
    assert near(serve.still(), [0, 0, 0], 0.05)


def test_the_jog_keys_step_the_camera(serve: Serve, page: Any) -> None:
    body = page.find_element("tag name", "body")
    body.send_keys("4")  # 15° steps
    assert page.find_element("id", "step").text == "15"
    from selenium.webdriver.common.keys import Keys

    body.send_keys(Keys.ARROW_LEFT)
    assert near(serve.still(), [15, 0, 0], 0.2)
    body.send_keys("3", Keys.ARROW_LEFT, Keys.ARROW_LEFT, Keys.ARROW_LEFT)  # in a burst
    assert near(serve.still(gap=1.0), [30, 0, 0], 0.2)  # every step counts, as in jog
    body.send_keys("2", Keys.ARROW_DOWN)  # 1° steps; down looks down: tilt +
    assert near(serve.still(), [30, 1, 0], 0.2)


def test_the_joystick_curve_has_a_deadband_and_expo(page: Any) -> None:
    curve = page.execute_async_script(
        "const done = arguments[0];"
        "import('./joystick.js').then(m => done({deadband: m.DEADBAND,"
        " points: Array.from({length: 401}, (_, i) => [i / 200 - 1, m.shaped(i / 200 - 1)])}));")
    deadband, points = curve["deadband"], curve["points"]
    assert 0 < deadband < 0.2
    for (x, y), (_, mirrored) in zip(points, reversed(points), strict=True):
        assert y == pytest.approx(-mirrored)  # left is right mirrored
        if abs(x) <= deadband:
            assert y == 0  # the stick's slack near the centre moves nothing
        else:
            assert 0 < abs(y) <= abs(x)  # expo: gentler than linear, fine control near centre
    outer = [y for x, y in points if x > deadband]
    assert all(b > a for a, b in itertools.pairwise(outer))  # smooth and monotonic
    assert outer[0] < 0.01 and outer[-1] == 1.0  # from rest at the deadband to full rate


def _hold_stick(page: Any, dx: int, dy: int) -> Any:
    from selenium.webdriver.common.action_chains import ActionChains

    stick = control(page, "joystick: pan and tilt rate")
    ActionChains(page).move_to_element(stick).click_and_hold().move_by_offset(dx, dy).perform()
    return stick


def test_the_joystick_pans_while_held_and_stops_on_release(serve: Serve, page: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains

    speed = control(page, "top speed °/s")
    speed.clear()
    speed.send_keys("60")
    steering = page.find_element("id", "steering")
    stick = _hold_stick(page, 130, 0)  # past full right: pan right at 60 °/s
    wait_for(lambda: serve.joints()[0] < -10, "the pan to turn right")
    assert stick.get_attribute("aria-valuetext").startswith("pan 1.00")
    assert steering.text == "turning"  # serve took the page's rates
    ActionChains(page).release().perform()
    released = serve.joints()[0]
    assert stick.get_attribute("aria-valuetext") == "still"
    wait_for(lambda: steering.text == "stopped", "serve to take the stop")  # not a lapse
    final = serve.still()
    assert abs(final[0] - released) < 30  # braked soon after (60°/s, 720°/s²)
    assert abs(final[1]) < 0.2 and abs(final[2]) < 0.2  # a pan, without tilting or rolling


def test_a_stop_wins_over_the_held_stick(serve: Serve, page: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains

    stick = _hold_stick(page, 130, 0)
    wait_for(lambda: serve.joints()[0] < -10, "the pan to turn right")
    ActionChains(page).send_keys(" ").perform()  # space: stop, with the mouse still down
    assert stick.get_attribute("aria-valuetext") == "still"
    stopped = serve.still()
    ActionChains(page).move_by_offset(-20, 0).pause(0.6).perform()  # the stick is let go
    assert near(serve.joints(), stopped, 0.05)
    ActionChains(page).release().perform()


def pixels(page: Any, element_id: str) -> Any:
    import matplotlib.image

    png = page.find_element("id", element_id).screenshot_as_png
    return matplotlib.image.imread(io.BytesIO(png), format="png")


def _changed(before: Any, after: Any) -> float:
    """The share of pixels that differ between two pictures of one element."""
    assert before.shape == after.shape
    return float((abs(before - after).sum(axis=-1) > 0.1).mean())


def test_the_3d_view_turns_with_the_gimbal(serve: Serve, page: Any) -> None:
    before = pixels(page, "scene")
    serve.move(joints=[60, -30, 20])
    wait_for(lambda: near(shown_numbers(page, "joints"), [60, -30, 20], 0.2), "the new pose")
    assert _changed(before, pixels(page, "scene")) > 0.02  # the drawing moved, not a pixel


def drawn_in(picture: Any, rgb: tuple[int, int, int]) -> int:
    """How many pixels of ``picture`` are drawn in colour ``rgb``."""
    return int((abs(picture[..., :3] - [c / 255 for c in rgb]).sum(axis=-1) < 0.08).sum())


def test_the_plot_draws_the_measured_joints(serve: Serve, page: Any) -> None:
    labels = [e.text for e in page.find_elements("css selector", "#plot .u-legend .u-label")]
    assert {"pan measured", "tilt measured", "roll measured"} <= set(labels)
    pan, tilt = (217, 72, 15), (47, 158, 68)  # their lines' colours
    before = pixels(page, "plot")  # a fresh page at home: roll's line hides the others
    serve.move(joints=[-50, 30, 0])
    time.sleep(0.5)  # a redraw or two
    after = pixels(page, "plot")
    assert drawn_in(after, pan) > drawn_in(before, pan) + 100
    assert drawn_in(after, tilt) > drawn_in(before, tilt) + 100


def drawn_camera_frame(page: Any, record: dict[str, Any]) -> Any:
    """The camera frame the 3-D view draws for ``record``'s sequence and joints (the
    last joint's: a pan-tilt head's second)."""
    return page.execute_async_script(
        "const [sequence, joints, done] = arguments;"
        "import('./view3d.js').then(m => done(m.linkFrames(sequence, joints).at(-1)));",
        record["sequence"], [math.radians(v) for v in record["joints_deg"].values()])


@pytest.mark.parametrize("config", ["sim-xm430-w350.toml", "yaw-roll-pitch.toml"])
def test_the_3d_view_draws_the_orientation_serve_reports(browser: Any, tmp_path: Path,
                                                         config: str) -> None:
    from gimbalctl import Quaternion

    server = Serve(tmp_path, port=f"sim://frames-{config.split('.')[0]}",
                   config=str(Path(__file__).parents[2] / "configs" / config))
    try:
        server.move(joints=[30, 20, 25])
        record = server.status()
        open_panel(browser, server.url)
        drawn = drawn_camera_frame(browser, record)
        expected = Quaternion(*record["quaternion"]).as_matrix()
        assert max(abs(drawn[i][j] - expected[i][j]) for i in range(3) for j in range(3)) < 1e-3
    finally:
        server.close()


def test_a_dropped_connection_stops_the_joystick(serve: Serve, browser: Any,
                                                 tmp_path: Path) -> None:
    serve.move(joints=[0, 0, 0])
    link = Link(serve.url)
    try:
        page = open_panel(browser, link.url)
        stick = _hold_stick(page, 130, 0)
        wait_for(lambda: serve.joints()[0] < -5, "the pan to turn right")
        link.cut()
        wait_for(lambda: page.find_element("id", "link").text.startswith("connection lost"),
                 "the page to see the loss")
        assert stick.get_attribute("aria-valuetext") == "still"
        stopped = serve.still()
        assert stopped[0] > -100  # serve let the last rate lapse
        link.restore()
        wait_for(lambda: page.find_element("id", "link").text == "connected", "reconnection")
        # the stick is still held by the mouse, but the page must not resume turning
        assert near(serve.still(), stopped, 0.1)
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(page).release().perform()
    finally:
        link.close()


def test_a_token_guards_the_api_and_the_panel_carries_it(browser: Any, tmp_path: Path) -> None:
    token = "panel-test-token-0123456789"
    file = tmp_path / "token"
    file.write_text(token + "\n")
    file.chmod(0o600)
    server = Serve(tmp_path, "--token-file", str(file), port="sim://guarded")
    try:
        assert server.call("status")[0] == 401
        # opened without the token, the page says what it lacks and does not connect
        browser.get(server.url + "/")
        error = browser.find_element("id", "error")
        wait_for(error.is_displayed, "the error line")
        assert "needs its access token" in error.text
        assert browser.find_element("id", "link").text != "connected"
        # with the address serve's user is given, it connects and steers
        server.headers["Authorization"] = f"Bearer {token}"
        server.move(joints=[25, 0, 0])
        open_panel(browser, server.url, f"#token={token}")
        assert "token" not in browser.current_url  # out of the address bar and history
        control(browser, "Home").click()
        wait_for(lambda: near(server.joints(), [0, 0, 0], 0.3), "the gimbal to go home")
    finally:
        server.close()
