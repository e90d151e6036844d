"""Take the screenshots of docs/viewer.md: the live view of a simulated teaching run (IBVS
following, the eye-in-hand camera), the replay view of a failed tending run at its failure and
that of an RRRL insertion (its decisions and state).

Needs Debian's Chromium (/usr/bin/chromium) and Playwright for Python (``.[dev]``)::

    python docs/viewer_screenshots.py [--out docs/images]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


def browser_page(p: Any) -> Any:
    b = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=["--no-sandbox"])
    return b, b.new_page(viewport={"width": 1400, "height": 860})


def live(p: Any, out: Path) -> None:
    from tendtree.experiments.teach_sim import teach_in_sim
    from tendtree.sim.config import CellConfig
    from tendtree.view.live import LiveView

    view = LiveView("teach (simulated cell)", port=0, quiet=True)
    done: dict[str, Any] = {}
    ticker = threading.Thread(
        target=lambda: done.update(res=teach_in_sim(CellConfig(), post_tick=view.hooks))
    )
    browser, page = browser_page(p)
    page.goto(view.url)
    page.wait_for_selector("body[data-ready='1']")
    ticker.start()
    # the robot follows the part by IBVS: the camera and the IBVS error are on the page
    page.wait_for_selector(".node[data-status='RUNNING'] .name >> text=Follow", timeout=300_000)
    page.wait_for_selector("#camera-panel:not([hidden])", timeout=60_000)
    time.sleep(6.0)
    page.screenshot(path=str(out / "viewer-live.png"))
    ticker.join()
    view.close(done["res"].run)
    browser.close()


def replay(p: Any, out: Path, insertion: str, name: str, button: str) -> None:
    from tendtree.episodes.reader import EpisodeLog
    from tendtree.episodes.writer import EpisodeLogger
    from tendtree.experiments.tend_sim import tend_in_sim
    from tendtree.sim.cell import SimCell
    from tendtree.sim.config import BaseErrorConfig, CellConfig
    from tendtree.sim.oracle import oracle_skill
    from tendtree.view.replay_doc import replay_document
    from tendtree.view.server import ViewServer, make_app

    cfg = CellConfig()
    skill = oracle_skill(SimCell(cfg))
    moved = cfg.replace(base_error=BaseErrorConfig(offset_mm=(3.0, 0.0)))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"0000-tend-{insertion}"
        log = EpisodeLogger(path, {"run": {"command": "tend"}}, namespace="/tend")
        log.close(tend_in_sim(skill, moved, insertion, post_tick=[log.on_tick]))
        doc = replay_document(EpisodeLog.open(path))
    with ViewServer(make_app(replay=doc), port=0) as server:
        browser, page = browser_page(p)
        page.goto(server.url())
        page.wait_for_selector("body[data-ready='1']")
        page.click(button)
        page.screenshot(path=str(out / name), full_page=True)
        browser.close()


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "images"))
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        replay(p, out, "none", "viewer-replay.png", "#btn-failure")
        replay(p, out, "rrrl", "viewer-replay-rrrl.png", "#btn-last")
        live(p, out)
    print(f"screenshots in {out}")


if __name__ == "__main__":
    main()
