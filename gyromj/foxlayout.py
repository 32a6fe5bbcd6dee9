"""The Foxglove / Lichtblick layout for gyromj's logs (``foxglove/gyromj-layout.json``), made here.

Two 3D panels (the mechanism whole, and the platform close-up on the magnified twin of
gyromj.foxscene) and seven plots. Each panel's title is written under the keys the viewers read
(``foxglovePanelTitle``, ``lichtblickPanelTitle``; a plain ``title`` is ignored), each plot's axes carry
their quantity and unit, legends sit beside the plots rather than over the curves, and the 3D panels
preload the transforms (so that a seek finds every frame at once).

``python scripts/make_layout.py`` writes the file; a test checks that the committed file is this one.
"""

from __future__ import annotations

from typing import Any

from gyromj.foxscene import TWIN_BODIES, twin_name
from gyromj.names import CORRECTION_MOTORS

# The frames the magnified twin copies (gyromj.foxscene), its root included
TWIN_FRAMES = ("platform", *TWIN_BODIES, "gyro1_rotor_indicator", "gyro2_rotor_indicator")
TIME_AXIS = "simulated time [s]"
LEGEND_WIDTH = 140  # px: the legend beside the plot, where it hides no curve


def _titled(config: dict[str, Any], title: str) -> dict[str, Any]:
    return {**config, "foxglovePanelTitle": title, "lichtblickPanelTitle": title}


def plot(title: str, unit: str, series: list[tuple[str, str]]) -> dict[str, Any]:
    """A plot of (message path, label) series against the simulated time; unit labels the y axis."""
    return _titled(
        {
            "paths": [
                {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label}
                for path, label in series
            ],
            "showXAxisLabels": True,
            "showYAxisLabels": True,
            "xAxisLabel": TIME_AXIS,
            "yAxisLabel": unit,
            "showLegend": True,
            "legendDisplay": "left",
            "showPlotValuesInLegend": False,
            "isSynced": True,
            "xAxisVal": "timestamp",
            "sidebarDimension": LEGEND_WIDTH,
        },
        title,
    )


def three_d(
    title: str,
    follow: str,
    distance: float,
    shown: str,
    hidden: str,
    hidden_frames: list[str],
    axis_scale: float,
    phi: float = 60.0,
) -> dict[str, Any]:
    """A 3D panel following a frame's position, drawing the geometry topic shown and not hidden, without
    the axes of hidden_frames, and without the lines the viewer draws from each frame to its parent."""
    return _titled(
        {
            "cameraState": {
                "distance": distance,
                "perspective": True,
                "phi": phi,
                "thetaOffset": 135.0,
                "targetOffset": [0, 0, 0],
                "target": [0, 0, 0],
                "targetOrientation": [0, 0, 0, 1],
                "fovy": 45,
                "near": 0.01,
                "far": 5000,
            },
            "followMode": "follow-position",
            "followTf": follow,
            "scene": {
                "enableStats": False,
                "transforms": {"showLabel": False, "axisScale": axis_scale, "lineWidth": 0, "enablePreloading": True},
            },
            "transforms": {f"frame:{name}": {"visible": False} for name in hidden_frames},
            "topics": {shown: {"visible": True}, hidden: {"visible": False}},
            "layers": {"grid": {"visible": False, "layerId": "foxglove.Grid"}},
            "publish": {
                "type": "point",
                "poseTopic": "/move_base_simple/goal",
                "pointTopic": "/clicked_point",
                "poseEstimateTopic": "/initialpose",
            },
            "imageMode": {},
        },
        title,
    )


def layout() -> dict[str, Any]:
    """The whole layout, as the viewers import it."""
    axes = ("roll", "pitch", "yaw")
    panels = {
        "3D!mechanism": three_d(
            "Mechanism (3D)", "pedestal", 9.0, "/scene", "/scene/magnified", [twin_name(n) for n in TWIN_FRAMES], 0.15
        ),
        "3D!platform": three_d(
            "Platform close-up, deviations magnified (3D)",  # by the log's --magnify, labelled in the view
            twin_name("platform"),
            0.8,
            "/scene/magnified",
            "/scene",
            list(TWIN_FRAMES),  # the true frames, where the twin is drawn
            0.04,  # the other frames' axes stay small at close range
            phi=72.0,  # from the side, where a tilt against the reference disc shows
        ),
        "Plot!platform_attitude": plot(
            "Platform inertial attitude (world frame, z-y-x Euler)",
            "angle [rad]",
            [
                ("/platform/state.roll", "φ_p"),
                ("/platform/state.pitch", "ϑ_p"),
                ("/platform/state.yaw", "ψ_p"),
                ("/platform/state.reference.pitch", "ϑ_p ref."),
                ("/platform/state.reference.yaw", "ψ_p ref."),
            ],
        ),
        "Plot!platform_error": plot(
            "Platform attitude error from its reference (world frame)",
            "angle [rad]",
            [(f"/platform/state.error.{a}", a) for a in (*axes, "norm")],
        ),
        "Plot!platform_rate": plot(
            "Platform inertial rate (platform axes, rate gyro)",
            "rate [rad/s]",
            [(f"/platform/state.{a}_rate", a) for a in axes],
        ),
        "Plot!gyros": plot(
            "Gyro gimbal angles from their null",
            "angle [rad]",
            [
                ("/gyros/state.gyro1_outer", "ϑ_g1"),
                ("/gyros/state.gyro1_inner", "ψ_g1"),
                ("/gyros/state.gyro2_outer", "ψ_g2"),
                ("/gyros/state.gyro2_inner", "ϑ_g2"),
            ],
        ),
        "Plot!spin": plot(
            "Rotor spin rate deviation from n_g",
            "rate [rad/s]",
            [("/gyros/state.gyro1_spin_deviation", "gyro1"), ("/gyros/state.gyro2_spin_deviation", "gyro2")],
        ),
        "Plot!motors": plot(
            "Correction moments, applied",
            "torque [N m]",
            [
                (f"/motors/torque.{name}.applied", name.replace("platform_", "").replace("gyro", "g").replace("_", " "))
                for name in CORRECTION_MOTORS
            ],
        ),
        "Plot!launcher_acc": plot(
            "Launcher inertial angular acceleration (world axes)",
            "acceleration [rad/s²]",
            [
                ("/launcher/state.pedestal.pitch_acc", "ped. pitch"),
                ("/launcher/state.pedestal.tilt_acc", "ped. tilt"),
                ("/launcher/state.turret.pitch_acc", "tur. pitch"),
                ("/launcher/state.turret.tilt_acc", "tur. tilt"),
            ],
        ),
    }

    def column(*items, split=None):
        """items stacked, each as tall as the others (or the first split % of two)"""
        second = items[1] if len(items) == 2 else column(*items[1:])
        return {
            "first": items[0],
            "second": second,
            "direction": "column",
            "splitPercentage": split or 100 / len(items),
        }

    def row(first, second, split):
        return {"first": first, "second": second, "direction": "row", "splitPercentage": split}

    mosaic = row(
        column("3D!mechanism", "3D!platform", split=55),
        row(
            column("Plot!platform_attitude", "Plot!platform_error", "Plot!platform_rate"),
            column("Plot!gyros", "Plot!spin", "Plot!motors", "Plot!launcher_acc"),
            50,
        ),
        38,
    )
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": mosaic,
    }


__all__ = ["layout"]
