"""Open a gyromj log with its layout in Lichtblick (the open-source fork of Foxglove Studio), headless.

    .venv/bin/python scripts/viewer.py RUN.mcap [--layout foxglove/gyromj-layout.json]
        [--bundle DIR] [--out SHOTS] [--seek 0.5]

Serves the viewer's static web build, the log and the layout on 127.0.0.1 (with the HTTP Range
requests the viewer reads an MCAP file by), opens them in headless Chromium through Playwright, waits
until every plot has drawn its data to the end of the log, then reports what a person would see: the
panels' titles, which plots drew data, the alerts, the console's errors, the 3D panels' own logs; the
time the log took to open (to the player, and to every plot drawn to its end) and the browser's memory
(JavaScript heap and the resident memory of all its processes). Screenshots go to --out.

Needs the viewer's build (``--bundle``, default: the ``shared/viewer/lichtblick-web`` folder beside the
repository, or $GYROMJ_VIEWER_BUNDLE), Debian's ``chromium`` and ``playwright`` from PyPI (never
``playwright install``: it downloads browsers). :func:`missing` says what is absent.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import http.server
import io
import json
import os
import re
import shutil
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from urllib.parse import quote

REPO = Path(__file__).resolve().parent.parent
DEFAULT_BUNDLE = REPO.parent / "shared" / "viewer" / "lichtblick-web"
CHROMIUM = ("/usr/lib/chromium/chromium", "/usr/bin/chromium", "/usr/bin/chromium-browser")
# Software WebGL for the 3D panels on a machine without a GPU.
CHROMIUM_ARGS = [
    "--use-angle=swiftshader",
    "--use-gl=angle",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--enable-precise-memory-info",
]


def bundle_dir() -> Path:
    return Path(os.environ.get("GYROMJ_VIEWER_BUNDLE", DEFAULT_BUNDLE))


def chromium() -> str | None:
    return next((c for c in CHROMIUM if os.path.exists(c)), None) or shutil.which("chromium")


def missing() -> str | None:
    """Why the viewer cannot be run here (None when it can)."""
    if not (bundle_dir() / "index.html").is_file():
        return f"no Lichtblick web build at {bundle_dir()} (set GYROMJ_VIEWER_BUNDLE)"
    if chromium() is None:
        return "no Chromium (Debian: apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "no playwright (pip install playwright)"
    return None


class _RangeHandler(http.server.SimpleHTTPRequestHandler):
    """Static files with HTTP Range requests (206, suffix ranges, 416), which the viewer reads MCAP by;
    /data/NAME serves the files given by name."""

    files: dict[str, Path] = {}

    def log_message(self, *args) -> None:  # quiet
        pass

    def handle(self) -> None:
        try:
            super().handle()
        except (ConnectionResetError, BrokenPipeError):  # the viewer cancels range reads it no longer needs
            pass

    def translate_path(self, path: str) -> str:
        name = path.split("?")[0].removeprefix("/data/")
        if path.startswith("/data/") and name in self.files:
            return str(self.files[name])
        return super().translate_path(path)

    def send_head(self):
        spec = self.headers.get("Range")
        path = Path(self.translate_path(self.path))
        if not spec or not path.is_file():
            return super().send_head()
        size = path.stat().st_size
        match = re.fullmatch(r"bytes=(\d*)-(\d*)", spec.strip())
        if not match or (not match[1] and not match[2]):
            self.send_error(416)
            return None
        if match[1]:
            start, end = int(match[1]), int(match[2]) if match[2] else size - 1
        else:
            start, end = max(0, size - int(match[2])), size - 1
        end = min(end, size - 1)
        if start > end or start >= size:
            self.send_response(416)
            self.send_header("Content-Range", f"bytes */{size}")
            self.end_headers()
            return None
        f = path.open("rb")
        f.seek(start)
        self.send_response(206)
        self.send_header("Content-Type", self.guess_type(str(path)))
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.send_header("Content-Length", str(end - start + 1))
        self.end_headers()
        return _Limited(f, end - start + 1)

    def end_headers(self) -> None:
        self.send_header("Accept-Ranges", "bytes")
        super().end_headers()


class _Limited(io.RawIOBase):
    """A file read only for n bytes (copyfile reads to the end)."""

    def __init__(self, f, n: int):
        self.f, self.left = f, n

    def read(self, size: int = -1) -> bytes:
        size = self.left if size < 0 else min(size, self.left)
        data = self.f.read(size)
        self.left -= len(data)
        return data

    def close(self) -> None:
        self.f.close()


@contextlib.contextmanager
def serve(bundle: Path, files: dict[str, Path]):
    """A server on a free port of 127.0.0.1 for the bundle at / and the files at /data/NAME; yields its URL."""
    handler = type("Handler", (_RangeHandler,), {"files": files})
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(bundle)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


@dataclass
class Panel:
    key: str  # the layout's panel id, e.g. "Plot!spin"
    title: str  # the title the viewer shows in the panel's toolbar
    has_data: bool | None = None  # plots: the canvas holds coloured curve pixels (None for 3D panels)
    data_to_end: bool | None = None  # plots: ... also in the last tenth of its width
    logs: list[str] = field(default_factory=list)  # 3D panels: their own log entries, once loaded
    logs_after_seek: list[str] | None = None  # ... and after the seek (None: no seek)
    frames: int | None = None  # 3D panels: the number of transforms (frames) the panel resolved


@dataclass
class Report:
    url: str
    panels: list[Panel]
    alerts: list[str]  # the Alerts tab's titles
    console_errors: list[str]  # console errors and page errors
    console_warnings: list[str]
    player_s: float  # from navigation to the player's controls
    plots_drawn_s: float | None  # ... to every plot drawn to the log's end (None: not within the time)
    js_heap_mb: float | None
    browser_rss_mb: float | None
    screenshots: list[str]

    def to_dict(self) -> dict:
        return asdict(self)


def _coloured_fraction(png: bytes, box: dict) -> tuple[float, float]:
    """(whole box, its last tenth): the fraction of pixel columns of the box (a plot's canvas) in the
    screenshot png holding a saturated colour (a curve; axes, grid and text are grey)."""
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    x, y = int(box["x"]), int(box["y"])
    rgb = rgb[y : y + int(box["height"]), x : x + int(box["width"])]
    chroma = rgb.max(axis=2) - rgb.min(axis=2)
    columns = (chroma > 80).any(axis=0)
    tail = columns[int(len(columns) * 0.9) :]
    return float(columns.mean()), float(tail.mean()) if len(tail) else 0.0


def open_log(
    mcap: Path,
    layout: Path,
    out: Path | None = None,
    bundle: Path | None = None,
    timeout_s: float = 180.0,
    seek: float | None = None,
    size: tuple[int, int] = (1920, 1080),
) -> Report:
    """Open mcap with layout in the viewer and report what it shows (see the module's docstring)."""
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright

    panels_config = json.loads(Path(layout).read_text())["configById"]
    bundle = Path(bundle or bundle_dir())
    shots: list[str] = []
    console: list[tuple[str, str]] = []
    with serve(bundle, {"run.mcap": Path(mcap), "layout.json": Path(layout)}) as base:
        url = (
            f"{base}/?ds=remote-file&ds.url={quote(base + '/data/run.mcap', safe='')}"
            f"&layoutUrl={quote(base + '/data/layout.json', safe='')}"
        )
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium(), headless=True, args=CHROMIUM_ARGS)
            page = browser.new_context(viewport={"width": size[0], "height": size[1]}).new_page()
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
            t0 = time.monotonic()
            page.goto(url, wait_until="load")
            page.wait_for_selector('[data-testid="play-button"]', timeout=timeout_s * 1000)
            player_s = time.monotonic() - t0

            def windows():
                return {
                    key: page.locator(f'[data-testid="panel-mouseenter-container {key}"]').first
                    for key in panels_config
                }

            def plot_state() -> dict[str, tuple[float, float]]:
                """Each plot's coloured fractions, from one screenshot of the page cropped to its canvas."""
                boxes = {}  # every plot, None while its canvas is not (or no longer) in the page
                for key, window in windows().items():
                    if key.startswith("Plot!"):
                        canvas = window.locator("canvas").first
                        try:
                            boxes[key] = canvas.bounding_box(timeout=5_000) if canvas.count() else None
                        except PlaywrightError:  # re-drawn (detached) between the two calls
                            boxes[key] = None
                try:
                    png = page.screenshot(timeout=20_000)
                except PlaywrightError:  # the page too busy to answer
                    return {key: (0.0, 0.0) for key in boxes}
                return {key: _coloured_fraction(png, box) if box else (0.0, 0.0) for key, box in boxes.items()}

            plots_drawn_s, state = None, {}
            while time.monotonic() - t0 < timeout_s:
                state = plot_state()
                if state and all(tail > 0 for _, tail in state.values()):
                    plots_drawn_s = time.monotonic() - t0
                    break
                page.wait_for_timeout(1000)
            page.wait_for_timeout(2000)  # the 3D panels draw a frame or two more
            heap = page.evaluate("() => performance.memory ? performance.memory.usedJSHeapSize : null")
            rss = _browser_rss_mb()

            def screenshots(name: str, panel_prefix: str) -> None:
                """The page as name.png, and each 3D panel as panel_prefix-3D-KEY.png."""
                if out is None:
                    return
                out.mkdir(parents=True, exist_ok=True)
                shots.append(str(out / f"{name}.png"))
                page.screenshot(path=shots[-1])
                for key, window in windows().items():
                    if key.startswith("3D!"):
                        shots.append(str(out / f"{panel_prefix}-{key.replace('!', '-')}.png"))
                        window.screenshot(path=shots[-1])

            screenshots("1-loaded", "2")
            logs_at_load = {key: _panel_logs(page, w) for key, w in windows().items() if key.startswith("3D!")}
            logs_after = {}
            if seek is not None:
                slider = page.locator('[data-testid="playback-slider"]').first
                box = slider.bounding_box()
                slider.click(position={"x": box["width"] * seek, "y": box["height"] / 2}, force=True)
                page.wait_for_timeout(4000)
                screenshots(f"3-seek-{seek:g}", f"3-seek-{seek:g}")
                logs_after = {key: _panel_logs(page, w) for key, w in windows().items() if key.startswith("3D!")}
            frames = {key: _frame_count(page, w) for key, w in windows().items() if key.startswith("3D!")}
            panels = []
            for key, window in windows().items():
                title = window.locator('[data-testid="mosaic-drag-handle"] .MuiTypography-root').first
                panel = Panel(key, title.inner_text(timeout=5000).strip() if title.count() else "")
                if key in state:
                    panel.has_data, panel.data_to_end = state[key][0] > 0, state[key][1] > 0
                if key.startswith("3D!"):
                    panel.logs, panel.logs_after_seek = logs_at_load[key], logs_after.get(key)
                    panel.frames = frames[key]
                panels.append(panel)
            alerts = _alerts(page)
            if out is not None:
                shots.append(str(out / "4-alerts.png"))
                page.screenshot(path=shots[-1])
            browser.close()
    errors = [text for kind, text in console if kind in ("error", "pageerror")]
    warnings = [text for kind, text in console if kind == "warning"]
    return Report(
        url,
        panels,
        alerts,
        errors,
        warnings,
        round(player_s, 2),
        None if plots_drawn_s is None else round(plots_drawn_s, 2),
        None if heap is None else round(heap / 2**20, 1),
        None if rss is None else round(rss, 1),
        shots,
    )


def _panel_logs(page, window) -> list[str]:
    button = window.locator('button[title^="Show logs"]').first
    if not button.count() or not button.is_enabled():
        return []
    button.click(timeout=5000, force=True)
    page.wait_for_timeout(1000)
    text = window.inner_text(timeout=5000)
    window.locator('button[title="Hide logs"]').first.click(timeout=5000, force=True)
    return [line for line in text.splitlines() if line.startswith("[")]


def _frame_count(page, window) -> int | None:
    """The "Transforms (N)" count of the panel's settings (the frames it knows)."""
    window.locator('button[title="Settings"]').first.click(timeout=5000)
    page.wait_for_timeout(1000)
    text = page.locator('[data-testid="sidebar-left"]').inner_text(timeout=5000)
    match = re.search(r"Transforms \((\d+)\)", text)
    return int(match[1]) if match else None


def _alerts(page) -> list[str]:
    if not page.locator('[data-testid="alerts-left"]').is_visible():
        page.click('[data-testid="left-sidebar-button"]', timeout=5000)
        page.wait_for_timeout(500)
    page.click('[data-testid="alerts-left"]', timeout=5000)
    page.wait_for_timeout(1000)
    text = page.locator('[data-testid="sidebar-left"]').inner_text(timeout=5000)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    # the sidebar's tab names (and the alert count beside "Alerts") precede the alerts' titles and texts
    skip = {"Panel", "Topics", "Alerts", "Layouts"}
    return [line for line in lines if line not in skip and not line.isdigit() and line != "No alerts found"]


def _browser_rss_mb() -> float | None:
    try:
        import psutil
    except ImportError:
        return None
    total = sum(
        p.info["memory_info"].rss
        for p in psutil.process_iter(["name", "memory_info"])
        if p.info["name"] and "chrom" in p.info["name"] and p.info["memory_info"]
    )
    return total / 2**20 or None


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mcap", type=Path)
    parser.add_argument("--layout", type=Path, default=REPO / "foxglove" / "gyromj-layout.json")
    parser.add_argument("--bundle", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=None, help="folder for screenshots")
    parser.add_argument("--seek", type=float, default=None, help="also seek to this fraction of the log")
    parser.add_argument("--timeout", type=float, default=300.0)
    a = parser.parse_args()
    if reason := missing():
        raise SystemExit(f"viewer: {reason}")
    report = open_log(a.mcap, a.layout, a.out, a.bundle, a.timeout, a.seek)
    print(json.dumps(report.to_dict(), indent=1, ensure_ascii=False))
