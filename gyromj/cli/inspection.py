"""What the command line shows of scenarios, scenes and logs: ``gyromj scenarios``, ``params``, ``info``,
``plot``, ``export-mjcf`` and ``view``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from gyromj.cli.common import EXIT_BAD_INPUT, load_scenario, output_file, output_folder


def cmd_scenarios(args: argparse.Namespace) -> int:
    from gyromj.scenario import DEFAULT_SCENARIO, bundled_scenarios

    for b in bundled_scenarios():
        mark = " (default)" if b.name == DEFAULT_SCENARIO else ""
        print(f"{b.name:<22} {b.description}{mark}")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from gyromj.scenario import field_info

    s = load_scenario(args)
    for key, value in s.flat().items():
        info = field_info(key)
        unit = (info.json_schema_extra or {}).get("unit", "-")
        print(f"{key:<40} {value!s:<28} {unit:<10} {info.description or ''}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from gyromj.logread import describe, scan

    info = scan(Path(args.log))
    print(describe(info))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from gyromj.logread import scan
    from gyromj.outputs import replacing_folder
    from gyromj.plots import plot_log
    from gyromj.progress import note

    log = Path(args.log)
    out = output_folder(args.out, "--out", args)
    scan(log)  # fails early and clearly on a file that is not MCAP
    with replacing_folder(out, args.force, tell=note, keep=(log,)) as folder:
        written = plot_log(log, folder)
    for path in written:
        print(out / path.name)
    return 0


def cmd_export_mjcf(args: argparse.Namespace) -> int:
    from gyromj.model import build, scene_xml
    from gyromj.outputs import write_text

    out = output_file(args.out, "OUT", args, (".xml",))
    s = load_scenario(args)
    scene = build(s)
    write_text(out, scene_xml(scene), args.force)
    print(f"scene of {s.name} written to {out} (open it with: python -m mujoco.viewer --mjcf={out})")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from gyromj.model import build

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("gyromj view: no display (DISPLAY is not set); use `gyromj run` for headless runs", file=sys.stderr)
        return EXIT_BAD_INPUT
    s = load_scenario(args)
    display = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
    if not _display_opens():  # MuJoCo's viewer would print GLFW's raw lines and exit 1
        print(f"gyromj view: the display {display!r} cannot be opened (GLFW cannot initialise on it); check "
              "DISPLAY, or use `gyromj run` for headless runs", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    import mujoco.viewer

    scene = build(s)
    mujoco.viewer.launch(scene.model, scene.make_data())
    return 0


def _display_opens() -> bool:
    """Whether GLFW (MuJoCo's viewer's window library) initialises on this display; its warnings kept quiet."""
    import warnings

    try:
        import glfw
    except ImportError:  # no GLFW binding here: let the viewer say what it needs
        return True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            opened = bool(glfw.init())
        except Exception:  # noqa: BLE001 - the binding raises its own GLFWError, or fails to load the library
            return False
        if opened:
            glfw.terminate()
        return opened
