"""A run's log opened in a real Foxglove-compatible viewer (Lichtblick's web build, headless Chromium).

Skips, saying why, where the viewer's build, Chromium or Playwright is absent (scripts/viewer.py's
``missing``). The screenshots are kept for a person to look at: in $GYROMJ_VIEWER_SHOTS, or the test's
temporary folder (printed).
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

from gyromj.cli import main

REPO = Path(__file__).resolve().parent.parent
LAYOUT = REPO / "foxglove" / "gyromj-layout.json"


def _load_viewer():
    spec = importlib.util.spec_from_file_location("gyromj_viewer", REPO / "scripts" / "viewer.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


viewer = _load_viewer()
pytestmark = pytest.mark.skipif(viewer.missing() is not None, reason=f"viewer test: {viewer.missing()}")


@pytest.fixture(scope="module")
def opened(tmp_path_factory):
    """A 2 s default-scenario run (no companion) opened with the layout, then sought to 60 % of it."""
    folder = tmp_path_factory.mktemp("viewer")
    log = folder / "battlefield.mcap"
    status = main(["run", "--duration", "2", "--set", "study.control_off_baseline=false", "--out", str(log)])
    assert status == 0
    shots = Path(os.environ.get("GYROMJ_VIEWER_SHOTS", folder / "shots"))
    report = viewer.open_log(log, LAYOUT, out=shots, seek=0.6)
    (shots / "report.json").write_text(json.dumps(report.to_dict(), indent=1, ensure_ascii=False))
    print(f"viewer screenshots and report: {shots}")
    return log, report


def test_no_alert_and_no_console_error(opened):
    # The viewer's alerts include two advisories the layout and the topic rates are made to avoid: topics
    # above 60 Hz, and transform preloading off.
    _, report = opened
    assert report.alerts == []
    assert report.console_errors == []


def test_every_panel_shows_its_title(opened):
    _, report = opened
    panels = json.loads(LAYOUT.read_text())["configById"]
    assert {p.key: p.title for p in report.panels} == {k: c["lichtblickPanelTitle"] for k, c in panels.items()}


def test_every_plot_draws_its_data_to_the_end_of_the_log(opened):
    _, report = opened
    plots = [p for p in report.panels if p.key.startswith("Plot!")]
    assert len(plots) == 7
    assert [p.key for p in plots if not (p.has_data and p.data_to_end)] == []


def test_the_3d_panels_resolve_every_frame_and_lose_none_after_loading(opened):
    # Every frame of /tf (the bodies, rotor indicators, road, mounts and magnified twin, and the world)
    # is known to both 3D panels; their logs hold the start-up entries of the first frame before /tf
    # arrives, and nothing more after a seek (without transform preloading, each seek added "Frame
    # pedestal not found").
    import gyromj
    from gyromj.foxscene import TransformTree

    _, report = opened
    scene = gyromj.build(gyromj.load_scenario("battlefield"))
    tree = TransformTree(scene)
    frames = {name for parent, child, _, _ in tree.frames(tree.snapshot(scene.make_data())) for name in (parent, child)}
    for panel in (p for p in report.panels if p.key.startswith("3D!")):
        assert panel.frames == len(frames), panel.key
        assert panel.logs_after_seek == panel.logs, panel.key
