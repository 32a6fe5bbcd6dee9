"""The signals a control engineer plots, read from the scene's sensors and state once per sample.

One :class:`Signals` per scene resolves every address once; :meth:`Signals.sample` returns a dict of
topic -> message body (plain floats), the same dicts the MCAP log writes and the tests read back.
Angles in rad, rates in rad/s, accelerations in rad/s^2, torques in N m, lengths in m.

Inertial angles are Euler angles (roll about x, pitch about y, yaw about z, z-y-x order) of the body's
attitude in the world frame, which travels with the vehicle at V_p (see gyromj.road). Inertial angular
accelerations are world-frame components: pitch about y, tilt about x.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from gyromj.model import CORNERS, GYRO_GIMBALS, MISSILES, PLATFORM_JOINTS, SPIN_JOINTS, Scene

# The seven correction motors (paper: M_kp1..3 and the gyro torquers M_kg), in this order everywhere.
CORRECTION_MOTORS = (*PLATFORM_JOINTS, *GYRO_GIMBALS)


def quat_to_euler(quat: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions [w, x, y, z] -> (n, 3) [roll, pitch, yaw], z-y-x order, rad."""
    w, x, y, z = np.asarray(quat, dtype=float).T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def _euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """quat_to_euler for one quaternion in plain floats (cheaper than numpy at this size)."""
    sin_pitch = min(1.0, max(-1.0, 2 * (w * y - z * x)))
    return (
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        math.asin(sin_pitch),
        math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    )


class Signals:
    """Resolved addresses of every logged signal of a scene."""

    def __init__(self, scene: Scene):
        m = scene.model
        self.scene = scene

        def sensor(name: str) -> list[int]:
            s = m.sensor(name)
            return list(range(int(s.adr[0]), int(s.adr[0] + s.dim[0])))

        def qadr(name: str) -> int:
            return int(m.joint(name).qposadr[0])

        def vadr(name: str) -> int:
            return int(m.joint(name).dofadr[0])

        launcher = ("vehicle_heave", "vehicle_pitch", "vehicle_roll", "pedestal_z", "pedestal_pitch", "pedestal_tilt")
        launcher += ("turret_z", "turret_pitch", "turret_tilt")
        # One gather per array per sample; the layout of each gathered list is fixed here.
        self.q_index = np.array(
            [qadr(j) for j in (*PLATFORM_JOINTS, *GYRO_GIMBALS, *launcher, *(f"{n}_rail" for n in MISSILES))]
        )
        self.v_index = np.array([vadr(j) for j in (*PLATFORM_JOINTS, *GYRO_GIMBALS, *SPIN_JOINTS)])
        self.sensor_index = np.array(
            sensor("platform_attitude")
            + sensor("vehicle_attitude")
            + sensor("pedestal_attitude")
            + sensor("turret_attitude")
            + sensor("platform_imu_gyro")
            + sensor("pedestal_angacc")
            + sensor("turret_angacc")
        )
        self.platform_attitude_index = np.array(sensor("platform_attitude"))
        self.road_mocap = np.array([m.body(f"road_{c}").mocapid[0] for c in CORNERS])
        self.motor_ids = np.array([m.actuator(name).id for name in CORRECTION_MOTORS])
        self.force_index = np.array([*self.motor_ids, *(m.actuator(name).id for name in SPIN_JOINTS)])

    def platform_attitude(self, d: mujoco.MjData) -> tuple[float, float, float]:
        """Inertial (roll, pitch, yaw) of the platform, rad."""
        return _euler(*d.sensordata[self.platform_attitude_index].tolist())

    def sample(self, d: mujoco.MjData) -> dict[str, dict[str, Any]]:
        """Every topic's message body at the current state (call after mj_forward)."""
        q = d.qpos[self.q_index].tolist()
        v = d.qvel[self.v_index].tolist()
        sd = d.sensordata[self.sensor_index].tolist()
        force = d.actuator_force[self.force_index].tolist()
        command = d.ctrl[self.motor_ids].tolist()
        road = d.mocap_pos[self.road_mocap, 2].tolist()
        control = self.scene.control
        ref = control.reference.tolist()
        ff = control.feedforward.tolist()
        corr = control.correction.tolist()

        att = _euler(*sd[0:4])
        euler = {"vehicle": _euler(*sd[4:8]), "pedestal": _euler(*sd[8:12]), "turret": _euler(*sd[12:16])}
        rate = sd[16:19]
        angacc = {"pedestal": sd[19:22], "turret": sd[22:25]}
        err = (att[0] - ref[0], att[1] - ref[1], att[2] - ref[2])

        vehicle = {
            "heave": q[7],
            "pitch": q[8],
            "roll": q[9],
            "inertial_pitch": euler["vehicle"][1],
            "inertial_roll": euler["vehicle"][0],
        }
        launcher: dict[str, Any] = {"vehicle": vehicle}
        for k, body in ((10, "pedestal"), (13, "turret")):
            launcher[body] = {
                "z": q[k],
                "pitch": q[k + 1],
                "tilt": q[k + 2],
                "inertial_pitch": euler[body][1],
                "inertial_tilt": euler[body][0],
                "pitch_acc": angacc[body][1],
                "tilt_acc": angacc[body][0],
            }
        launcher["missiles"] = dict(zip(MISSILES, q[16:20]))
        launcher["road"] = dict(zip(CORNERS, road))
        return {
            "/platform/state": {
                "roll": att[0],
                "pitch": att[1],
                "yaw": att[2],
                "roll_rate": rate[0],
                "pitch_rate": rate[1],
                "yaw_rate": rate[2],
                "error": {
                    "roll": err[0],
                    "pitch": err[1],
                    "yaw": err[2],
                    "norm": math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2),
                },
                "reference": {
                    "roll": ref[0],
                    "pitch": ref[1],
                    "yaw": ref[2],
                    "roll_rate": ref[3],
                    "pitch_rate": ref[4],
                    "yaw_rate": ref[5],
                },
                "gimbal": {
                    "yaw": q[0],
                    "pitch": q[1],
                    "roll": q[2],
                    "yaw_rate": v[0],
                    "pitch_rate": v[1],
                    "roll_rate": v[2],
                },
            },
            "/gyros/state": {
                "gyro1_outer": q[3],
                "gyro1_inner": q[4],
                "gyro2_outer": q[5],
                "gyro2_inner": q[6],
                "gyro1_outer_rate": v[3],
                "gyro1_inner_rate": v[4],
                "gyro2_outer_rate": v[5],
                "gyro2_inner_rate": v[6],
                "gyro1_spin_rate": v[7],
                "gyro2_spin_rate": v[8],
                "gyro1_spin_torque": force[7],
                "gyro2_spin_torque": force[8],
            },
            "/motors/torque": {
                name: {"command": command[i], "applied": force[i], "feedforward": ff[i], "correction": corr[i]}
                for i, name in enumerate(CORRECTION_MOTORS)
            },
            "/launcher/state": launcher,
        }


def json_schema(title: str, example: dict[str, Any]) -> dict[str, Any]:
    """A JSON Schema (with a title, so Foxglove names the schema) for a message shaped like example."""

    def node(value: Any) -> dict[str, Any]:
        if isinstance(value, dict):
            return {
                "type": "object",
                "properties": {k: node(v) for k, v in value.items()},
                "required": list(value),
                "additionalProperties": False,
            }
        if isinstance(value, bool):
            return {"type": "boolean"}
        if isinstance(value, int):
            return {"type": "integer"}
        return {"type": "number"}

    schema = node(example)
    schema["title"] = title
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema


TOPIC_SCHEMAS = {
    "/platform/state": "gyromj.PlatformState",
    "/gyros/state": "gyromj.GyroState",
    "/motors/torque": "gyromj.MotorTorques",
    "/launcher/state": "gyromj.LauncherState",
}
