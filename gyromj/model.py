"""Build the scene: compose the MJCF files with MjSpec and write the parameter set into them by name.

``build(scenario)`` returns a :class:`Scene` holding the compiled model, its named operating point
(static equilibrium, rotors at speed) and the addresses the run loop needs.
"""

from __future__ import annotations

import re
import sys
import warnings
from collections.abc import Iterable
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from gyromj.errors import ConfigError, ImpossibleInertia
from gyromj.names import (
    CORNERS,
    EXCITATION_HELD,
    GYRO_GIMBALS,
    LAUNCHER_JOINTS,
    MISSILES,
    MOUNT_SIGNS,
    OPERATING_POINT,
    PLATFORM_JOINTS,
    SPIN_JOINTS,
)
from gyromj.parameters import Gyro
from gyromj.rotations import mat_to_quat, quat_to_euler, rot_y, rot_z
from gyromj.scenario import Scenario, checked


def sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    """Where a named sensor's values lie in ``d.sensordata``."""
    sensor = model.sensor(name)
    return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))


def mjcf_dir() -> Path:
    """The folder of the bundled MJCF files."""
    return Path(str(resources.files("gyromj.mjcf")))


@dataclass(frozen=True)
class TurretLayout:
    """Where the turret's parts sit, in the turret frame (origin at S_v, axes of the pedestal).

    S_v is the centre of mass of the turret platform, the rail guide and the four missiles.
    """

    origin_in_pedestal: np.ndarray  # S_v in the pedestal frame, m
    base: np.ndarray  # centre of the turret elements' upper ends (on the azimuth axis), m
    platform_com: np.ndarray
    platform_rot: np.ndarray  # turret platform axes (azimuth psi_pv about z)
    trunnion: np.ndarray  # elevation axis point
    rail_rot: np.ndarray  # rail guide axes (azimuth, then elevation theta_pv)
    rail_com: np.ndarray
    missile_com: tuple[np.ndarray, ...]


def turret_layout(s: Scenario) -> TurretLayout:
    """Place the turret's parts from the configuration (azimuth, elevation) of the scenario."""
    t, ms = s.turret, s.missiles
    base_in_pedestal = np.array([0.0, 0.0, s.pedestal.turret_mount_height + t.mount_length])
    platform_rot = rot_z(t.azimuth)
    rail_rot = platform_rot @ rot_y(-t.elevation)  # -theta about y raises the rails' x axis
    platform_com = base_in_pedestal + np.array([0.0, 0.0, t.platform_com_height])
    trunnion = platform_com + np.array([0.0, 0.0, t.rail_pivot_height])
    rail_com = trunnion + rail_rot @ np.array(t.rail_guide_com)
    missile_com = tuple(
        trunnion + rail_rot @ np.array([ms.rear_x + ms.length / 2, sy * ms.rail_offset_y, sz * ms.rail_offset_z])
        for sy, sz in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    )
    masses = [t.platform_mass, t.rail_guide_mass] + [ms.mass] * 4
    points = [platform_com, rail_com, *missile_com]
    s_v = sum(m * p for m, p in zip(masses, points)) / sum(masses)
    return TurretLayout(
        origin_in_pedestal=s_v,
        base=base_in_pedestal - s_v,
        platform_com=platform_com - s_v,
        platform_rot=platform_rot,
        trunnion=trunnion - s_v,
        rail_rot=rail_rot,
        rail_com=rail_com - s_v,
        missile_com=tuple(p - s_v for p in missile_com),
    )


def missile_inertia(s: Scenario) -> list[float]:
    """Solid cylinder along x: [polar, transverse, transverse], kg m^2."""
    m, r, length = s.missiles.mass, s.missiles.diameter / 2, s.missiles.length
    transverse = m * (3 * r**2 + length**2) / 12
    return [m * r**2 / 2, transverse, transverse]


def _set_inertial(body: mujoco.MjsBody, mass: float, inertia, pos=(0.0, 0.0, 0.0), rot=None) -> None:
    body.mass = mass
    body.inertia = list(inertia)
    body.ipos = list(pos)
    body.iquat = [1.0, 0.0, 0.0, 0.0] if rot is None else list(mat_to_quat(rot))
    body.explicitinertial = True


def _write_launcher(spec: mujoco.MjSpec, s: Scenario) -> None:
    v, p, t, ms = s.vehicle, s.pedestal, s.turret, s.missiles

    vehicle = spec.body("vehicle")
    vehicle.pos = [0.0, 0.0, v.cg_height]
    _set_inertial(vehicle, v.sprung_mass, [v.roll_inertia, v.pitch_inertia, v.yaw_inertia])
    hull = spec.geom("vehicle_hull")
    hull.size = [v.wheelbase / 2 + 0.9, v.track / 2 + 0.2, 0.45]  # visual only
    hull.pos = [0.0, 0.0, 0.1]
    spec.site("vehicle_imu").pos = [0.0, 0.0, 0.0]

    for corner in CORNERS:
        sx = 1.0 if corner[0] == "f" else -1.0
        sy = 1.0 if corner[1] == "l" else -1.0
        wheel_pos = [sx * v.wheelbase / 2, sy * v.track / 2, v.wheel_radius - v.cg_height]
        wheel = spec.body(f"wheel_{corner}")
        wheel.pos = wheel_pos
        _set_inertial(wheel, v.unsprung_mass, v.unsprung_inertia)
        joint = spec.joint(f"suspension_{corner}")
        joint.stiffness = [v.suspension_stiffness, 0.0, 0.0]  # linear term only
        joint.damping = [v.suspension_damping, 0.0, 0.0]  # linear term only
        spec.geom(f"wheel_{corner}").size = [v.wheel_radius, 0.2, 0.0]
        road = spec.body(f"road_{corner}")
        road.pos = [wheel_pos[0], wheel_pos[1], 0.0]
        tyre = spec.tendon(f"tyre_{corner}")
        tyre.stiffness = [v.tyre_stiffness, 0.0, 0.0]  # linear term only
        tyre.damping = [v.tyre_damping, 0.0, 0.0]  # linear term only
        tyre.springlength = [-1.0, -1.0]  # unloaded at the nominal pose (length = wheel radius)

    # Pedestal: S_w sits com_height above the elements' upper ends, the elements stand on the vehicle deck.
    deck = np.array(v.pedestal_position)
    pedestal = spec.body("pedestal")
    pedestal.pos = list(deck + [0.0, 0.0, p.mount_length + p.com_height])
    _set_inertial(pedestal, p.mass, [p.tilt_inertia, p.pitch_inertia, p.yaw_inertia])
    box = spec.geom("pedestal_body")
    box.size = [x / 2 for x in p.size]
    box.pos = [0.0, 0.0, p.size[2] / 2 - p.com_height]
    spec.site("pedestal_imu").pos = [0.0, 0.0, 0.0]
    for i, (sx, sy) in enumerate(MOUNT_SIGNS, start=1):
        xy = [sx * p.mount_half_length, sy * p.mount_half_width]
        spec.site(f"vehicle_pedestal_mount_{i}").pos = list(deck + [xy[0], xy[1], 0.0])
        spec.site(f"pedestal_mount_{i}").pos = [xy[0], xy[1], -p.com_height]
        element = spec.tendon(f"pedestal_mount_{i}")
        element.stiffness = [p.mount_stiffness[i - 1], 0.0, 0.0]  # linear term only
        element.damping = [p.mount_damping[i - 1], 0.0, 0.0]  # linear term only
        element.springlength = [-1.0, -1.0]  # unloaded at the nominal pose (length = mount_length)
        txy = [sx * t.mount_half_length, sy * t.mount_half_width]
        spec.site(f"pedestal_turret_mount_{i}").pos = [txy[0], txy[1], p.turret_mount_height]
    spec.site("tgp_mount_pedestal").pos = list(p.tgp_position)

    layout = turret_layout(s)
    turret = spec.body("turret")
    turret.pos = list(layout.origin_in_pedestal)
    spec.site("turret_imu").pos = [0.0, 0.0, 0.0]
    for i, (sx, sy) in enumerate(MOUNT_SIGNS, start=1):
        spec.site(f"turret_mount_{i}").pos = list(
            layout.base + [sx * t.mount_half_length, sy * t.mount_half_width, 0.0]
        )
        element = spec.tendon(f"turret_mount_{i}")
        element.stiffness = [t.mount_stiffness[i - 1], 0.0, 0.0]  # linear term only
        element.damping = [t.mount_damping[i - 1], 0.0, 0.0]  # linear term only
        element.springlength = [-1.0, -1.0]
    spec.site("tgp_mount_turret").pos = list(t.tgp_position)

    platform = spec.body("turret_platform")
    platform.pos = list(layout.platform_com)
    platform.quat = list(mat_to_quat(layout.platform_rot))
    _set_inertial(platform, t.platform_mass, t.platform_inertia)
    spec.geom("turret_platform_body").size = [t.platform_radius, 0.08, 0.0]

    rails = spec.body("rail_guide")
    # The rail guide's frame sits at the trunnion; its CoM is rail_guide_com from there, along its axes.
    rails.pos = list(layout.platform_rot.T @ (layout.trunnion - layout.platform_com))
    rails.quat = list(mat_to_quat(rot_y(-t.elevation)))
    _set_inertial(rails, t.rail_guide_mass, t.rail_guide_inertia, pos=t.rail_guide_com)
    rail_box = spec.geom("rail_guide_body")
    rail_box.size = [x / 2 for x in t.rail_guide_size]
    rail_box.pos = [t.rail_guide_com[0], 0.0, 0.0]

    inertia = missile_inertia(s)
    for name, com in zip(MISSILES, layout.missile_com):
        body = spec.body(name)
        body.pos = list(layout.rail_rot.T @ (com - layout.trunnion))
        _set_inertial(body, ms.mass, inertia)
        joint = spec.joint(f"{name}_rail")
        joint.range = [0.0, ms.rail_length + ms.length]
        spec.geom(f"{name}_body").size = [ms.diameter / 2, ms.length / 2, 0.0]
        latch = spec.equality(f"{name}_latch")
        latch.solref = [ms.latch_timeconst, 1.0]


def _write_gyro(spec: mujoco.MjSpec, index: int, g: Gyro, position: list[float], spin_axis: int) -> None:
    """Gyro ``index`` at ``position`` (platform frame) with its rotor spinning about platform axis
    ``spin_axis`` (0 = x, 1 = y)."""
    outer = spec.body(f"gyro{index}_outer_frame")
    outer.pos = list(position)
    _set_inertial(outer, g.outer_frame_mass, g.outer_frame_inertia)
    _set_inertial(spec.body(f"gyro{index}_inner_frame"), g.inner_frame_mass, g.inner_frame_inertia)
    rotor_inertia = [g.rotor_equatorial_inertia] * 3
    rotor_inertia[spin_axis] = g.rotor_polar_inertia
    _set_inertial(spec.body(f"gyro{index}_rotor"), g.rotor_mass, rotor_inertia)
    for gimbal in ("outer", "inner"):
        joint = spec.joint(f"gyro{index}_{gimbal}")
        joint.damping = [g.gimbal_damping, 0.0, 0.0]  # linear term only
        joint.frictionloss = g.gimbal_friction
        joint.range = [-g.gimbal_range, g.gimbal_range]
        torquer = spec.actuator(f"gyro{index}_{gimbal}")
        torquer.ctrlrange = [-g.torquer_limit, g.torquer_limit]
    spin_motor = spec.actuator(f"gyro{index}_spin")
    spin_motor.gainprm[0] = g.spin_motor_gain
    spin_motor.biasprm[2] = -g.spin_motor_gain
    spin_motor.forcerange = [-g.spin_motor_limit, g.spin_motor_limit]
    r = g.rotor_radius
    spec.geom(f"gyro{index}_outer_frame").size = [1.6 * r, 0.004, 0.0]  # visual only
    spec.geom(f"gyro{index}_inner_frame").size = [1.3 * r, 1.3 * r, 1.3 * r]
    spec.geom(f"gyro{index}_rotor").size = [r, 0.4 * r, 0.0]
    marker = spec.geom(f"gyro{index}_rotor_marker")
    marker.size = [0.15 * r, 0.15 * r, 0.15 * r]
    # The marker sits on the rim, off the spin axis, so that the rotor's turning shows.
    marker_pos = [0.0, 0.0, 0.0]
    marker_pos[2] = 0.9 * r
    marker_pos[spin_axis] = 0.45 * r
    marker.pos = marker_pos


def _write_platform(spec: mujoco.MjSpec, s: Scenario) -> None:
    pl = s.platform
    _set_inertial(spec.body("outer_frame"), pl.outer_frame_mass, pl.outer_frame_inertia)
    _set_inertial(spec.body("inner_frame"), pl.inner_frame_mass, pl.inner_frame_inertia)
    _set_inertial(spec.body("platform"), pl.mass, pl.inertia, pos=[0.0, 0.0, -pl.imbalance])
    payload = spec.body("payload")
    payload.pos = list(pl.payload_position)
    _set_inertial(payload, pl.payload_mass, pl.payload_inertia)
    for name in PLATFORM_JOINTS:
        joint = spec.joint(name)
        joint.damping = [pl.bearing_damping, 0.0, 0.0]  # linear term only
        joint.frictionloss = pl.bearing_friction
        if name != "platform_yaw":
            joint.range = [-pl.tilt_range, pl.tilt_range]
        else:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        spec.actuator(name).ctrlrange = [-pl.motor_limit, pl.motor_limit]
    # Visual sizes of the frames (not physical: geoms carry no mass here).
    spec.geom("outer_frame").size = [0.26, 0.26, 0.015]
    spec.geom("outer_frame").pos = [0.0, 0.0, -0.2]
    spec.geom("inner_frame").size = [0.22, 0.02, 0.12]
    spec.geom("platform_deck").size = [0.17, 0.17, 0.01]
    spec.geom("platform_deck").pos = [0.0, 0.0, -0.09]
    spec.geom("payload_box").size = [0.125, 0.125, 0.075]
    spec.site("platform_imu").pos = [0.0, 0.0, 0.0]
    _write_gyro(spec, 1, s.gyro1, pl.gyro1_position, spin_axis=0)
    _write_gyro(spec, 2, s.gyro2, pl.gyro2_position, spin_axis=1)


def build_spec(s: Scenario, lock: Iterable[str] = ()) -> mujoco.MjSpec:
    """Compose the scene and write the parameter set. Joints named in ``lock`` are removed, which welds
    their body to its parent (used to study one body with the others held)."""
    folder = mjcf_dir()
    scene = mujoco.MjSpec.from_file(str(folder / "scene.xml"))
    launcher = mujoco.MjSpec.from_file(str(folder / "launcher.xml"))
    tgp = mujoco.MjSpec.from_file(str(folder / "gyro_platform.xml"))
    _write_platform(tgp, s)
    # where the platform stands: set before attaching it (an attached spec keeps the site's pose at that time)
    mount = s.pedestal if s.platform.mount == "pedestal" else s.turret
    launcher.site(f"tgp_mount_{s.platform.mount}").pos = list(mount.tgp_position)
    with quiet_empty_prefix():
        scene.attach(launcher, frame=scene.worldbody.add_frame(), prefix="")
        scene.attach(tgp, site=scene.site(f"tgp_mount_{s.platform.mount}"), prefix="")
    _write_launcher(scene, s)
    if s.control.state_source != "ideal":
        add_sensed(scene, s)
    scene.option.timestep = s.sim.timestep
    scene.option.integrator = {
        "RK4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    }[s.sim.integrator]
    for name in lock:
        joint = scene.joint(name)
        if joint is None:
            raise KeyError(f"cannot lock unknown joint {name!r}")
        for eq in list(scene.equalities):
            if eq.type == mujoco.mjtEq.mjEQ_JOINT and name in (eq.name1, eq.name2):
                scene.delete(eq)
        for act in list(scene.actuators):
            if act.target == name:
                scene.delete(act)
        for sensor in list(scene.sensors):
            if sensor.objtype == mujoco.mjtObj.mjOBJ_JOINT and sensor.objname == name:
                scene.delete(sensor)
        scene.delete(joint)
    return scene


def sensed_sensors(s: Scenario) -> dict[str, str]:
    """The realisable sensors' names (``sensed_*``) and the ideal sensor each one reads."""
    mount = s.platform.mount
    names = [f"{j}_angle" for j in (*GYRO_GIMBALS, *PLATFORM_JOINTS)]
    names += ["platform_imu_gyro", f"{mount}_imu_gyro", f"{mount}_imu_accel"]
    return {f"sensed_{n}": n for n in names}


def add_sensed(spec: mujoco.MjSpec, s: Scenario) -> None:
    """Add a copy of each realisable sensor that the engine delays by ``sensors.delay`` (MuJoCo's own
    sensor delay: each reading comes from its history buffer at time - delay). Noise, bias and
    quantisation are added by :mod:`gyromj.sensors`; the engine's ``noise`` attribute is metadata only."""
    delay = s.sensors.delay
    nsample = round(delay / s.sim.timestep) + 2 if delay > 0 else 0  # the buffer spans the delay, with margin
    for name, ideal in sensed_sensors(s).items():
        source = next(x for x in spec.sensors if x.name == ideal)
        spec.add_sensor(
            name=name,
            type=source.type,
            objtype=source.objtype,
            objname=source.objname,
            nsample=nsample,
            delay=delay,
        )


FREE_BASE = "platform_base"  # the free body the gyro platform stands on in platform_on_free_base


def platform_on_free_base(scene: Scene) -> mujoco.MjModel:
    """The gyro platform alone, on a free body placed as the mount's centre of mass (where the mount's IMU
    is): the model the programmed control uses when it knows the base only through that IMU. Its free
    joint takes the base's measured attitude, angular velocity and acceleration (body axes) and the
    linear acceleration of that point, so mj_inverse needs nothing of the launcher's state."""
    s, m = scene.scenario, scene.model
    folder = mjcf_dir()
    spec = mujoco.MjSpec.from_file(str(folder / "scene.xml"))
    tgp = mujoco.MjSpec.from_file(str(folder / "gyro_platform.xml"))
    _write_platform(tgp, s)
    # the platform's outermost frame where the scene has it on the mount body (its pose in the parent)
    outer = m.body("outer_frame")
    imu = m.site(f"{s.platform.mount}_imu")
    if (
        np.any(m.site_pos[imu.id])
        or np.any(m.site_quat[imu.id] != [1, 0, 0, 0])
        or (m.site_bodyid[imu.id] != m.body_parentid[outer.id])
    ):
        raise ValueError("platform_on_free_base: the mount's IMU must be at the origin of the body the platform is on")
    tgp.body("outer_frame").pos, tgp.body("outer_frame").quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    base = spec.worldbody.add_body(name=FREE_BASE, mass=1.0, inertia=[1.0, 1.0, 1.0])
    base.add_freejoint(name=FREE_BASE)
    site = base.add_site(name="free_base_mount", pos=m.body_pos[outer.id].copy(), quat=m.body_quat[outer.id].copy())
    with quiet_empty_prefix():
        spec.attach(tgp, site=site, prefix="")
    spec.option.timestep = s.sim.timestep
    return compile_spec(spec)


@contextmanager
def engine_warnings(say: bool = True):
    """MuJoCo's warnings during a run, heard by gyromj rather than by MuJoCo's default handler (which
    prints them raw and writes MUJOCO_LOG.TXT into the user's folder): with say, each different one is said
    once on stderr at the end (a run clears the list when it diverged: its PhysicsError names the warning);
    without, none (a caller that checks the outcome itself, as the linearisation's finite differences).
    Yields the list of messages heard."""
    heard: list[str] = []
    previous = mujoco.get_mju_user_warning()

    def hear(message: str) -> None:
        if message not in heard:
            heard.append(message)

    mujoco.set_mju_user_warning(hear)
    try:
        yield heard
    finally:
        mujoco.set_mju_user_warning(previous)
        for message in heard[:3] if say else ():
            print(f"  MuJoCo warned: {' '.join(message.split())}", file=sys.stderr)


_EMPTY_PREFIX = "Attaching a spec with an empty prefix"


@contextmanager
def quiet_empty_prefix():
    """Silence MuJoCo's note on attaching without a prefix, and nothing else: names are unique across
    the three MJCF files, and saving the composed scene (mj_saveLastXML) is tested to reload."""
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if _EMPTY_PREFIX not in message:
            if previous is not None:
                previous(message)
            else:
                warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_EMPTY_PREFIX)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def scene_xml(scene: Scene) -> str:
    """The compiled scene as one self-contained MJCF document with its numbers and its operating point
    (keyframe): ``mujoco.MjModel.from_xml_string`` and MuJoCo's ``simulate`` load it. MuJoCo's writer
    prints 6 significant digits, so the reloaded model equals this one to that precision; the timestep
    is written in full (1/6 ms to 6 digits would make the 1 ms control period 6 steps of 1.000002 ms)."""
    with quiet_empty_prefix():
        text = scene.spec.to_xml()
    timestep = repr(float(scene.model.opt.timestep))
    return re.sub(r'(<option\b[^>]*?\btimestep=")[^"]*"', lambda m: f'{m.group(1)}{timestep}"', text, count=1)


# Which parameters give each body's inertia, for the message when MuJoCo refuses one.
INERTIA_PARAMETERS = {
    "vehicle": "vehicle.roll_inertia, vehicle.pitch_inertia, vehicle.yaw_inertia",
    "pedestal": "pedestal.tilt_inertia, pedestal.pitch_inertia, pedestal.yaw_inertia",
    "turret_platform": "turret.platform_inertia",
    "rail_guide": "turret.rail_guide_inertia",
}


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        # the compiler's warnings reach MuJoCo's warning callback (engine_warnings, or its default handler)
        # and the bindings' Python UserWarning too: the second would say each twice
        with quiet_empty_prefix(), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return spec.compile()
    except ValueError as exc:
        text = str(exc)
        if "inertia must satisfy" not in text:
            # MuJoCo's compiler's other refusals (a mass or size below its minimum): its lines as one, with
            # the parameter of the element it names
            found = re.search(r"Element name '([^']*)'", text)
            element = found.group(1) if found else ""
            mapped = INERTIA_PARAMETERS.get(element)
            named = (f"body {element!r} (its mass, or {mapped})" if mapped else
                     f"the scene's element {element!r}" if element else "the scene")  # fmt: skip
            first = text.strip().splitlines()[0].removeprefix("Error: ") if text.strip() else "refused"
            raise ConfigError(f"{named}: MuJoCo's compiler refuses it: {first}") from None
        # MuJoCo's two lines ("Error: inertia must satisfy A + B >= C ...", "Element name 'x', ...") as one
        found = re.search(r"Element name '([^']*)'", text)
        body = found.group(1) if found else "?"
        named = INERTIA_PARAMETERS.get(body, f"the inertia of body {body!r}")
        raise ImpossibleInertia(
            f"{named}: no rigid body has these principal inertias (each must be at most the sum of the other "
            f"two, A + B >= C); body {body!r}"
        ) from None


@dataclass
class Scene:
    """A compiled scene and its operating point."""

    scenario: Scenario
    spec: mujoco.MjSpec
    model: mujoco.MjModel

    def has_joint(self, name: str) -> bool:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0

    def make_data(self) -> mujoco.MjData:
        """New MjData at the operating point, with forward quantities computed."""
        data = mujoco.MjData(self.model)
        key = self.model.keyframe(OPERATING_POINT).id
        mujoco.mj_resetDataKeyframe(self.model, data, key)
        mujoco.mj_forward(self.model, data)
        return data


def build(s: Scenario, lock: Iterable[str] = (), equilibrium: bool = True) -> Scene:
    """Compile the scene and add its named operating point: the launcher at static equilibrium, the
    platform at its initial angles, and the rotors at n_g with their spin motors commanding n_g.
    (The world frame travels with the vehicle, so V_p enters through the road, see gyromj.road.)"""
    from gyromj import arguments

    checked(s, "s")
    lock = arguments.strings("lock", lock, "['platform_yaw']")
    held = LAUNCHER_JOINTS if s.fixed_base else EXCITATION_HELD if s.excitation.kind == "pedestal" else ()
    if s.missiles.launch_count:  # a salvo needs the rails, also on a held launcher
        held = tuple(j for j in held if not j.endswith("_rail"))
    locked = tuple(lock) + tuple(j for j in held if j not in lock)
    spec = build_spec(s, locked)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)

    def present(name: str) -> bool:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0

    if equilibrium and any(present(j) for j in LAUNCHER_JOINTS):
        wheels = [model.body(f"wheel_{c}").id for c in CORNERS]
        mocap = [model.body(f"road_{c}").mocapid[0] for c in CORNERS]
        for _ in range(3):  # the road points follow the wheels' small horizontal shift under load
            static_equilibrium(model, data, [j for j in LAUNCHER_JOINTS if present(j)])
            data.mocap_pos[mocap, :2] = data.xpos[wheels, :2]
    if all(present(j) for j in PLATFORM_JOINTS):
        set_platform_attitude(model, data, s.platform.initial_angles)
    for name, gyro in zip(SPIN_JOINTS, (s.gyro1, s.gyro2)):
        if present(name):
            data.joint(name).qvel = gyro.spin_rate
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) >= 0:
            data.actuator(name).ctrl = gyro.spin_rate
    spec.add_key(
        name=OPERATING_POINT,
        qpos=data.qpos.copy(),
        qvel=data.qvel.copy(),
        ctrl=data.ctrl.copy(),
        mpos=data.mocap_pos.flatten().copy(),
        mquat=data.mocap_quat.flatten().copy(),
    )
    model = compile_spec(spec)
    return Scene(scenario=s, spec=spec, model=model)


def set_platform_attitude(model: mujoco.MjModel, data: mujoco.MjData, angles: Iterable[float]) -> None:
    """Turn the platform's gimbals so that its inertial attitude (yaw, pitch, roll, z-y-x) is ``angles``
    whatever the base's static pose: a few fixed-point steps, each joint taking its axis's remainder."""
    yaw, pitch, roll = angles
    target = np.array([roll, pitch, yaw])  # quat_to_euler's order
    qadr = [model.joint(j).qposadr[0] for j in ("platform_roll", "platform_pitch", "platform_yaw")]
    sensor = model.sensor("platform_attitude")
    attitude = slice(int(sensor.adr[0]), int(sensor.adr[0] + 4))
    data.qpos[qadr] = target
    for _ in range(20):
        mujoco.mj_forward(model, data)
        error = target - quat_to_euler(data.sensordata[attitude][None, :])[0]
        data.qpos[qadr] += error
        if np.max(np.abs(error)) < 1e-12:
            break
    mujoco.mj_forward(model, data)


def static_equilibrium(
    model: mujoco.MjModel, data: mujoco.MjData, joints: Iterable[str], iterations: int = 8, tol: float = 1e-9
) -> None:
    """Move the named single-DOF joints to where their generalised forces balance (velocities zero).

    Newton's method on r(q) = M qacc restricted to those DOFs, with a finite-difference Jacobian;
    the springs are linear, so two or three iterations converge.
    """
    dofs = np.array([model.joint(j).dofadr[0] for j in joints])
    qadr = np.array([model.joint(j).qposadr[0] for j in joints])
    data.qvel[:] = 0.0
    spin_ctrl = data.ctrl.copy()
    data.ctrl[:] = 0.0  # the equilibrium of the unactuated launcher

    def residual() -> np.ndarray:
        mujoco.mj_forward(model, data)
        force = np.zeros(model.nv)
        mujoco.mj_mulM(model, data, force, data.qacc)
        return force[dofs].copy()

    eps = 1e-6
    for _ in range(iterations):
        r = residual()
        if not r.any():  # balanced to the last bit: a Jacobian by differences could then be singular
            break
        jac = np.zeros((len(dofs), len(dofs)))
        for k, adr in enumerate(qadr):
            data.qpos[adr] += eps
            jac[:, k] = (residual() - r) / eps
            data.qpos[adr] -= eps
        try:
            step = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:  # ("Singular matrix", naming nothing)
            raise ConfigError(
                "the launcher's static equilibrium cannot be found (its stiffness matrix is singular): a mass, "
                "inertia or stiffness far out of range; check the launcher's parameters"
            ) from None
        data.qpos[qadr] += step
        if np.max(np.abs(step)) < tol:
            break
    data.ctrl[:] = spin_ctrl
    mujoco.mj_forward(model, data)
