"""End to end in a real browser: Debian's headless Chromium driven by Playwright against the
service running as its own process on 127.0.0.1."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from coactive.datasets.dataset import Dataset
from tests.browser import have_chromium, launch
from tests.labeling.service._util import ServerProcess

PROGRESS = "document.getElementById('progress').textContent === '{}'"
STATUS = "document.getElementById('status').textContent === '{}'"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not have_chromium(), reason="Debian chromium is not installed"),
]


def test_rate_with_a_key_and_rerank_in_chromium(dataset, tokens, task_ids, tmp_path):
    from playwright.sync_api import sync_playwright

    first_task = next(iter(task_ids))
    first = task_ids[first_task][0]
    server = ServerProcess(dataset, "--ratings-per-trajectory", "2").start()
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.goto(server.url + "/")
            # the token is asked once
            page.wait_for_selector("#login[open]")
            page.fill("#token-input", tokens["alice"])
            page.click("#token-save")
            page.wait_for_function(PROGRESS.format("0 of 12 rated"))
            assert page.text_content("#item") == "cereal box"
            assert "Signed in as alice" in page.text_content("#who")
            # the video plays: enough data, and time moves on
            page.wait_for_function(
                "(() => { const v = document.getElementById('likert-video');"
                " return v.readyState >= 3 && v.currentTime > 0.2; })()", timeout=20000)
            shot = Path(os.environ.get("COACTIVE_SCREENSHOT", tmp_path / "page.png"))
            page.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 10_000

            page.keyboard.press("4")  # rate with a key press
            page.wait_for_function(PROGRESS.format("1 of 12 rated"))
            assert "Saved rating 4" in page.text_content("#status")

            page.reload()  # the token is remembered
            page.wait_for_function(PROGRESS.format("1 of 12 rated"))
            assert page.eval_on_selector("#login", "d => d.open") is False

            page.click("button.mode[data-mode=rerank]")
            page.wait_for_selector("#ranking button.pick")
            n_shown = page.eval_on_selector_all("#ranking li", "els => els.length")
            assert n_shown == len(task_ids[first_task])
            page.wait_for_function(
                "(() => { const v = document.getElementById('rerank-top');"
                " return v.readyState >= 2; })()", timeout=20000)
            pick = page.get_attribute("#ranking button.pick >> nth=1", "data-id")
            page.click("#ranking button.pick >> nth=1")
            page.wait_for_function(STATUS.format("Saved your pick."))

            # side by side: both videos play, in sync; the down-arrow key says "about equal"
            page.click("button.mode[data-mode=pairwise]")
            page.wait_for_function(
                "(() => { const l = document.getElementById('pair-left'),"
                " r = document.getElementById('pair-right');"
                " return l.currentTime > 0.3 && r.currentTime > 0.3; })()", timeout=20000)
            drift = page.evaluate("Math.abs(document.getElementById('pair-left').currentTime"
                                  " - document.getElementById('pair-right').currentTime)")
            assert drift < 0.25
            left = page.evaluate("document.getElementById('pair-left').src")
            page.keyboard.press("ArrowDown")
            page.wait_for_function(STATUS.format("Saved your comparison."))
            browser.close()
    finally:
        if server.proc.poll() is None:
            server.stop()
    ds = Dataset(dataset)
    labels = ds.read_labels().to_pylist()
    assert [(r["trajectory_id"], r["labeller"], r["rating"], r["source"]) for r in labels] == [
        (first, "alice", 4, "human")]
    fb = ds.read_feedback().to_pylist()
    got = [(e["kind"], e["task_id"], e["shown_id"], e["feedback_id"], e["labeller"]) for e in fb]
    assert got[0] == ("rerank", first_task, first, pick, "alice")
    assert len(got) == 2 and got[1][0] == "pairwise" and fb[1]["preference"] == "equal"
    # the first pair offered: the task's first two trajectories, left and right
    assert (fb[1]["labeller"], fb[1]["shown_id"], fb[1]["other_id"]) == (
        "alice", first, task_ids[first_task][1])
    assert left.split("?")[0].endswith("videos/" + first_task + "/0.webm")
    assert pick == task_ids[first_task][2]  # the second pick button is rank 3


def test_nothing_sits_under_the_footer_at_1280x900(dataset, tokens, tmp_path):
    """The footer takes its own room below the scrolling page: at 1280x900 the rating view,
    its "Keys:" line included, is in view above it, and in every mode no content can scroll
    under it."""
    from playwright.sync_api import sync_playwright

    server = ServerProcess(dataset).start()
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(server.url + "/")
            page.evaluate(f"localStorage.setItem('coactive.token', {tokens['alice']!r})")
            page.goto(server.url + "/")
            page.wait_for_selector("#view-likert:not(.hidden) .hint")
            page.wait_for_function("document.getElementById('likert-video').readyState >= 1")
            geometry = """(() => {
                const r = (s) => document.querySelector(s).getBoundingClientRect();
                const f = r('footer'), pg = r('.page'), hint = r('#view-likert .hint');
                const at = document.elementFromPoint(hint.left + 5, (hint.top + hint.bottom) / 2);
                return {footer_top: f.top, footer_bottom: f.bottom, page_bottom: pg.bottom,
                        hint_bottom: hint.bottom, hint_seen: !!at.closest('#view-likert .hint'),
                        position: getComputedStyle(document.querySelector('footer')).position,
                        inner: innerHeight};
            })()"""
            g = page.evaluate(geometry)
            assert g["position"] == "static", g
            assert g["page_bottom"] <= g["footer_top"] + 0.5, g  # the scroll area ends above it
            assert g["footer_bottom"] <= g["inner"] + 0.5, g
            assert g["hint_bottom"] <= g["page_bottom"] and g["hint_seen"], g
            page.screenshot(path=str(tmp_path / "footer.png"))
            for mode in ("rerank", "pairwise"):
                page.click(f"button.mode[data-mode={mode}]")
                page.wait_for_selector(f"#view-{mode}:not(.hidden)")
                g = page.evaluate(geometry.replace("#view-likert .hint", "footer"))
                assert g["page_bottom"] <= g["footer_top"] + 0.5, (mode, g)
                # scrolled to the end, the page's last content is above the footer too
                page.evaluate("document.querySelector('.page').scrollTo(0, 1e6)")
                last = page.evaluate(f"document.querySelector('#view-{mode} .row')"
                                     ".getBoundingClientRect().bottom")
                assert last <= g["footer_top"], (mode, last, g)
            browser.close()
    finally:
        if server.proc.poll() is None:
            server.stop()
