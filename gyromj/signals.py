"""The signals a control engineer plots, read from the scene's sensors and state once per sample.

The field trees below define each topic's message (``gyromj.PlatformState`` ...); one
:class:`Signals` per scene resolves every address once. Angles in rad, rates in rad/s, accelerations
in rad/s^2, torques in N m, lengths in m.

Inertial angles are Euler angles (roll about x, pitch about y, yaw about z, z-y-x order) of the body's
attitude in the world frame, which travels with the vehicle at V_p (see gyromj.road). Inertial angular
accelerations are world-frame components: pitch about y, tilt about x.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from gyromj.controllers.record import ControlRecord
from gyromj.model import Scene, sensor_slice
from gyromj.names import (
    CORNERS,
    CORRECTION_MOTORS,
    GYRO_GIMBALS,
    LAUNCHER_JOINTS,
    MISSILES,
    PLATFORM_JOINTS,
    SPIN_JOINTS,
)
from gyromj.rotations import quat_to_euler

D = None  # a double field in the trees below

PLATFORM_STATE: dict[str, Any] = {
    "roll": D, "pitch": D, "yaw": D, "roll_rate": D, "pitch_rate": D, "yaw_rate": D,
    "error": {"roll": D, "pitch": D, "yaw": D, "norm": D},
    "reference": {"roll": D, "pitch": D, "yaw": D, "roll_rate": D, "pitch_rate": D, "yaw_rate": D},
    "gimbal": {"yaw": D, "pitch": D, "roll": D, "yaw_rate": D, "pitch_rate": D, "roll_rate": D},
}  # fmt: skip
GYRO_STATE: dict[str, Any] = {
    **{name: D for name in GYRO_GIMBALS},
    **{f"{name}_rate": D for name in GYRO_GIMBALS},
    "gyro1_spin_rate": D, "gyro2_spin_rate": D, "gyro1_spin_torque": D, "gyro2_spin_torque": D,
    "gyro1_spin_deviation": D, "gyro2_spin_deviation": D,  # spin rate - n_g [rad/s]
}  # fmt: skip
MOTOR_TORQUES: dict[str, Any] = {
    name: {"command": D, "applied": D, "feedforward": D, "correction": D} for name in CORRECTION_MOTORS
}
_BODY = {"z": D, "pitch": D, "tilt": D, "inertial_pitch": D, "inertial_tilt": D, "pitch_acc": D, "tilt_acc": D}
LAUNCHER_STATE: dict[str, Any] = {
    "vehicle": {"heave": D, "pitch": D, "roll": D, "inertial_pitch": D, "inertial_roll": D},
    "pedestal": dict(_BODY),
    "turret": dict(_BODY),
    "missiles": {name: D for name in MISSILES},
    "road": {c: D for c in CORNERS},
}
# topic: (message name, field tree)
TOPICS: dict[str, tuple[str, dict[str, Any]]] = {
    "/platform/state": ("PlatformState", PLATFORM_STATE),
    "/gyros/state": ("GyroState", GYRO_STATE),
    "/motors/torque": ("MotorTorques", MOTOR_TORQUES),
    "/launcher/state": ("LauncherState", LAUNCHER_STATE),
}


def row_layout(sizes: dict[str, int], start: int = 0) -> tuple[dict[str, slice], int]:
    """Where each named block of a row lies (its slice), the blocks in order from start, and the row's width."""
    slices = {}
    for key, n in sizes.items():
        slices[key] = slice(start, start + n)
        start += n
    return slices, start


class Signals:
    """Resolved addresses of every logged signal of a scene.

    ``gather`` copies the raw arrays of one control period into a row (cheap, in the run loop);
    ``columns`` turns a block of rows into every topic's fields at once (vectorised, in the writer).
    """

    def __init__(self, scene: Scene):
        m = scene.model
        self.scene = scene
        self.control = ControlRecord()  # the controller's record, once the run hands it (read_control)

        def sensor(name: str) -> list[int]:
            where = sensor_slice(m, name)
            return list(range(where.start, where.stop))

        present = scene.has_joint
        # Joints a scene has locked (a fixed base) read as zero.
        self.q = {
            j: int(m.joint(j).qposadr[0]) for j in (*PLATFORM_JOINTS, *GYRO_GIMBALS, *LAUNCHER_JOINTS) if present(j)
        }
        self.v = {j: int(m.joint(j).dofadr[0]) for j in (*PLATFORM_JOINTS, *GYRO_GIMBALS, *SPIN_JOINTS)}
        self.sensor = {
            name: sensor(name)
            for name in (
                "platform_attitude",
                "vehicle_attitude",
                "pedestal_attitude",
                "turret_attitude",
                "platform_imu_gyro",
                "pedestal_angacc",
                "turret_angacc",
            )
        }
        self.actuator = {name: m.actuator(name).id for name in (*CORRECTION_MOTORS, *SPIN_JOINTS)}
        self.spin_rate = (scene.scenario.gyro1.spin_rate, scene.scenario.gyro2.spin_rate)  # n_g [rad/s]
        self.road = {c: int(m.body(f"road_{c}").mocapid[0]) for c in CORNERS}
        # The row layout of gather(): time, then whole arrays in this order.
        sizes = {
            "qpos": m.nq,
            "qvel": m.nv,
            "sensordata": m.nsensordata,
            "force": m.nu,
            "ctrl": m.nu,
            "mocap_z": m.nmocap,
            "reference": 6,
            "feedforward": len(CORRECTION_MOTORS),
            "correction": len(CORRECTION_MOTORS),
        }
        self.slices, self.width = row_layout(sizes, start=1)

    def read_control(self, record: ControlRecord) -> None:
        self.control = record

    def gather(self, d: mujoco.MjData, row: np.ndarray) -> None:
        """Copy the raw arrays of the current state and the controller's record into row, (width,)."""
        sl = self.slices
        control = self.control
        row[0] = d.time
        row[sl["qpos"]] = d.qpos
        row[sl["qvel"]] = d.qvel
        row[sl["sensordata"]] = d.sensordata
        row[sl["force"]] = d.actuator_force
        row[sl["ctrl"]] = d.ctrl
        row[sl["mocap_z"]] = d.mocap_pos[:, 2]
        row[sl["reference"]] = control.reference
        row[sl["feedforward"]] = control.feedforward
        row[sl["correction"]] = control.correction

    def columns(self, rows: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Every topic's fields for a block of gathered rows (B, width): {topic: {dotted field: (B,)}}."""
        sl = self.slices
        qpos, qvel = rows[:, sl["qpos"]], rows[:, sl["qvel"]]
        sd, force, ctrl = rows[:, sl["sensordata"]], rows[:, sl["force"]], rows[:, sl["ctrl"]]
        ref, ff, corr = rows[:, sl["reference"]], rows[:, sl["feedforward"]], rows[:, sl["correction"]]
        mocap_z = rows[:, sl["mocap_z"]]

        def q(j):
            return qpos[:, self.q[j]] if j in self.q else np.zeros(len(rows))

        def v(j):
            return qvel[:, self.v[j]]

        euler = {
            b: quat_to_euler(sd[:, self.sensor[f"{b}_attitude"]]) for b in ("platform", "vehicle", "pedestal", "turret")
        }
        att = euler["platform"]
        rate = sd[:, self.sensor["platform_imu_gyro"]]
        err = att - ref[:, :3]
        platform = {
            "roll": att[:, 0], "pitch": att[:, 1], "yaw": att[:, 2],
            "roll_rate": rate[:, 0], "pitch_rate": rate[:, 1], "yaw_rate": rate[:, 2],
            "error.roll": err[:, 0], "error.pitch": err[:, 1], "error.yaw": err[:, 2],
            "error.norm": np.sqrt((err**2).sum(axis=1)),
            **{f"reference.{k}": ref[:, i] for i, k in enumerate(PLATFORM_STATE["reference"])},
            "gimbal.yaw": q("platform_yaw"), "gimbal.pitch": q("platform_pitch"), "gimbal.roll": q("platform_roll"),
            "gimbal.yaw_rate": v("platform_yaw"), "gimbal.pitch_rate": v("platform_pitch"),
            "gimbal.roll_rate": v("platform_roll"),
        }  # fmt: skip
        gyros = {name: q(name) for name in GYRO_GIMBALS}
        gyros.update({f"{name}_rate": v(name) for name in GYRO_GIMBALS})
        for i, name in enumerate(SPIN_JOINTS, start=1):
            gyros[f"gyro{i}_spin_rate"] = v(name)
            gyros[f"gyro{i}_spin_torque"] = force[:, self.actuator[name]]
            gyros[f"gyro{i}_spin_deviation"] = v(name) - self.spin_rate[i - 1]
        motors = {}
        for i, name in enumerate(CORRECTION_MOTORS):
            a = self.actuator[name]
            motors[f"{name}.command"] = ctrl[:, a]
            motors[f"{name}.applied"] = force[:, a]
            motors[f"{name}.feedforward"] = ff[:, i]
            motors[f"{name}.correction"] = corr[:, i]
        launcher = {
            "vehicle.heave": q("vehicle_heave"), "vehicle.pitch": q("vehicle_pitch"), "vehicle.roll": q("vehicle_roll"),
            "vehicle.inertial_pitch": euler["vehicle"][:, 1], "vehicle.inertial_roll": euler["vehicle"][:, 0],
        }  # fmt: skip
        for body in ("pedestal", "turret"):
            acc = sd[:, self.sensor[f"{body}_angacc"]]
            launcher.update(
                {
                    f"{body}.z": q(f"{body}_z"),
                    f"{body}.pitch": q(f"{body}_pitch"),
                    f"{body}.tilt": q(f"{body}_tilt"),
                    f"{body}.inertial_pitch": euler[body][:, 1],
                    f"{body}.inertial_tilt": euler[body][:, 0],
                    f"{body}.pitch_acc": acc[:, 1],
                    f"{body}.tilt_acc": acc[:, 0],
                }
            )
        launcher.update({f"missiles.{n}": q(f"{n}_rail") for n in MISSILES})
        launcher.update({f"road.{c}": mocap_z[:, self.road[c]] for c in CORNERS})
        return {
            "/platform/state": platform,
            "/gyros/state": gyros,
            "/motors/torque": motors,
            "/launcher/state": launcher,
        }

    def sample(self, d: mujoco.MjData) -> dict[str, dict[str, float]]:
        """Every topic's fields at the current state, {topic: {dotted field: value}} (after mj_forward)."""
        row = np.empty((1, self.width))
        self.gather(d, row[0])
        return {topic: {k: float(v[0]) for k, v in fields.items()} for topic, fields in self.columns(row).items()}
