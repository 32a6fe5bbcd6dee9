"""Every physical quantity of the scene, in SI units, with its source.

This module is the one place where numbers live. The MJCF files in ``gyromj/mjcf/`` hold structure only;
``gyromj.model`` writes these values into the scene by name, and the tests read them back from the
compiled ``MjModel``.

Each field states its unit and a source tag, explained with every group's sources in ``docs/sources.md``:

* ``P``: stated in Koruba, Dziopa & Krzysztofik (2010);
* ``V``: checked against a published source;
* ``D``: derived from physics with stated assumptions;
* ``R``: a commonly quoted figure not re-checked against a primary document;
* ``X``: chosen from a numerical test with MuJoCo;
* ``calibrated``: fitted to the paper's figures;
* ``estimate``: an engineering estimate made here; the reason is given.

Axes: z up, x forward, y left. The paper's pitch (about its lateral axis) is a rotation about y here; its
tilt (about its longitudinal axis) is a rotation about x (see the naming table of docs/design.md).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

# 2513.27 rad/s is 24 000 rpm = 400 rev/s, the synchronous speed of a 2-pole motor on 400 Hz (sources.md).
SPIN_400_HZ = 2.0 * math.pi * 400.0


def q(default: Any, unit: str, source: str, **rules: Any) -> Any:
    """A physical field: its default, unit and source tag, plus pydantic rules (gt, ge, le ...)."""
    return Field(default, description=source, json_schema_extra={"unit": unit}, **rules)


def qv(default: list[float], unit: str, source: str, n: int = 3, **rules: Any) -> Any:
    """A vector field of fixed length n."""
    return Field(
        default_factory=lambda: list(default),
        description=source,
        json_schema_extra={"unit": unit},
        min_length=n,
        max_length=n,
        **rules,
    )


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class Section(BaseModel):
    """A frozen, strictly typed section: unknown keys and wrong types are errors."""

    # allow_inf_nan=False: inf and nan are refused by every numeric rule (inf > 0 would pass a gt=0)
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


# --------------------------------------------------------------------------------------------------
# Vehicle and road
# --------------------------------------------------------------------------------------------------


class Vehicle(Section):
    """The carrier: a sprung body (heave, pitch, roll) on four suspension corners with point-follower tyres."""

    speed: float = q(0.0, "m/s", "V_p; scenario setting (sources.md §6: 5-15 m/s cross-country)", ge=0)
    sprung_mass: float = q(10000.0, "kg", "D: half-car of sources.md §6", gt=0)
    pitch_inertia: float = q(2.0e4, "kg m^2", "D: half-car of sources.md §6", gt=0)
    roll_inertia: float = q(
        4580.0,
        "kg m^2",
        "calibrated within 3000-9000 kg m^2 (sources.md §4), first 6000",
        gt=0,
    )
    yaw_inertia: float = q(2.2e4, "kg m^2", "estimate: slightly above the pitch inertia", gt=0)
    wheelbase: float = q(4.0, "m", "D: half-car of sources.md §6", gt=0)
    track: float = q(2.0, "m", "estimate: 2.5 m wide military truck", gt=0)
    cg_height: float = q(1.3, "m", "estimate: sprung-mass centre above the road at rest", gt=0)
    wheel_radius: float = q(0.55, "m", "estimate: 1.1 m military truck tyre", gt=0)
    unsprung_mass: float = q(
        422.0,
        "kg",
        "per corner; calibrated within 200-450 kg (sources.md §4), first 300",
        gt=0,
    )
    unsprung_inertia: list[Positive] = qv([35.0, 45.0, 35.0], "kg m^2", "estimate: wheel and hub, principal")
    suspension_stiffness: float = q(2.0e5, "N/m", "D: 4e5 N/m per axle, sources.md §6", gt=0)
    suspension_damping: float = q(
        1.47e4,
        "N s/m",
        "per corner; calibrated within 1e4-3e4 N s/m (sources.md §4), first 2e4",
        ge=0,
    )
    tyre_stiffness: float = q(
        1.33e6,
        "N/m",
        "per wheel; calibrated within 5e5-1.5e6 N/m (sources.md §4), first 1e6",
        gt=0,
    )
    tyre_damping: float = q(
        0.0,
        "N s/m",
        "per wheel; calibrated within 0-2000 N s/m (sources.md §4): the fit took it to its physical limit, 0",
        ge=0,
    )
    pedestal_position: list[float] = qv(
        [-1.2, 0.0, 0.7], "m", "estimate: the pedestal's mount plane on the rear deck, vehicle frame"
    )


ROAD_CLASSES = ("A", "B", "C", "D", "E", "F", "G", "H")


def iso8608_gd0(road_class: str) -> float:
    """Geometric-mean Gd(n0) of an ISO 8608 class [m^3]: 16e-6 m^3 for A, times 4 per class
    (V: sources.md §7, the class means of ISO 8608:1995)."""
    return 16e-6 * 4.0 ** ROAD_CLASSES.index(road_class)


class Road(Section):
    """The road under the wheels: flat, a deterministic profile (bump, washboard) or a random ISO 8608 one.

    The ISO profile has displacement PSD Gd(n) = Gd(n0) (n/n0)^-w, n0 = 0.1 cycle/m, over the band, and is
    periodic with period ``length``; the right track is correlated with the left by the coherence model
    of Project Chrono's RandomSurfaceTerrain (see gyromj.road).
    """

    model_config = ConfigDict(populate_by_name=True)

    profile: Literal["flat", "bump", "washboard", "iso8608"] = q("flat", "-", "scenario setting")
    bump_height: float = q(0.05, "m", "estimate: a 5 cm cosine bump", gt=0)
    bump_length: float = q(0.5, "m", "estimate: length of the cosine bump along the road", gt=0)
    bump_distance: float = q(3.0, "m", "scenario setting: bump start ahead of the front axle at t = 0", ge=0)
    washboard_amplitude: float = q(0.01, "m", "estimate: corrugation half-height", gt=0)
    washboard_wavelength: float = q(1.0, "m", "estimate: corrugation wavelength", gt=0)
    road_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"] = Field(
        "E",
        alias="class",
        description="V: ISO 8608 class (sources.md §7); E 'very poor' is the default cross-country road",
        json_schema_extra={"unit": "-"},
    )
    waviness: float = q(2.0, "-", "V: ISO 8608 waviness w (slope spectrum flat for w = 2)", gt=0, le=4)
    band: list[Positive] = qv([0.011, 2.83], "cycle/m", "R: the usual ISO 8608 band (sources.md §7)", n=2)
    length: float = q(2000.0, "m", "estimate: period of the random profile (longer runs repeat it)", gt=0)
    resolution: float = q(0.01, "m", "estimate: sample spacing of the profile (35 samples per shortest wave)", gt=0)
    coherence_omega: float = q(
        0.8, "rad/m", "V: Chrono RandomSurfaceTerrain's class-E coherence corner Omega_p (sources.md §7)", gt=0
    )
    coherence_exponent: float = q(0.5, "-", "V: Chrono's class-E coherence exponent p", ge=0)
    fade_in: float = q(5.0, "m", "estimate: the random profile rises from flat over this distance", ge=0)


# --------------------------------------------------------------------------------------------------
# Launcher: pedestal, turret, missiles
# --------------------------------------------------------------------------------------------------


class Pedestal(Section):
    """The pedestal (m_w, I_wx, I_wz) on four spring-damper elements k_w11..k_w14 / c_w11..c_w14.

    Elements are numbered 1 = front left, 2 = front right, 3 = rear right, 4 = rear left, at
    (+-mount_half_length, +-mount_half_width) from the pedestal's centre of mass S_w.
    """

    mass: float = q(
        388.0,
        "kg",
        "m_w; calibrated within 250-800 kg (sources.md §4), first 400",
        gt=0,
    )
    tilt_inertia: float = q(
        40.8,
        "kg m^2",
        "I_wx, about x; calibrated within 20-150 kg m^2 (sources.md §4), first 40",
        gt=0,
    )
    pitch_inertia: float = q(
        55.1,
        "kg m^2",
        "I_wz, about the lateral axis; calibrated within 25-180 kg m^2 (sources.md §4), first 55",
        gt=0,
    )
    yaw_inertia: float = q(60.0, "kg m^2", "estimate: about the vertical axis (not a DOF)", gt=0)
    mount_half_length: float = q(
        0.615,
        "m",
        "a; calibrated within 0.4-0.8 m (sources.md §4), first 0.6",
        gt=0,
    )
    mount_half_width: float = q(
        0.72,
        "m",
        "b; calibrated within 0.35-0.75 m (sources.md §4), before 0.67 (box estimate 0.5)",
        gt=0,
    )
    mount_length: float = q(0.25, "m", "estimate: free length of each element (vertical)", gt=0)
    mount_stiffness: list[Positive] = qv(
        [2.6e6] * 4,
        "N/m",
        "k_w11..k_w14; calibrated within 1e5-5e6 N/m (sources.md §4), before 2.19e6 (box estimate 1.5e5)",
        n=4,
    )
    mount_damping: list[NonNegative] = qv(
        [851.0] * 4,
        "N s/m",
        "c_w11..c_w14, zeta = c/sqrt(k m) = 0.016; calibrated within zeta 0.01-0.2 (sources.md §4), before 820",
        n=4,
    )
    com_height: float = q(
        0.197,
        "m",
        "S_w above the elements' upper ends; calibrated within 0.15-0.6 m (sources.md §4), first 0.35",
        gt=0,
    )
    size: list[float] = qv([1.4, 1.2, 0.7], "m", "estimate: visual box (length, width, height)")
    turret_mount_height: float = q(0.4, "m", "estimate: upper deck (turret elements' lower ends) above S_w", gt=0)
    tgp_position: list[float] = qv(
        [0.0, 0.0, 0.0],
        "m",
        "estimate: the gyro platform's centre of rotation in the pedestal frame, from S_w (at S_w, where every "
        "run so far had it)",
    )


class Turret(Section):
    """The turret: turret platform (m_pl) turned by the azimuth, and the four-rail guide system (m_pr) raised
    by the elevation, on four elements k_w21..k_w24 / c_w21..c_w24 (numbered as the pedestal's).

    Its I_vx, I_vz and I_vxz follow from the configuration: the model adds the parts' inertias by the
    parallel-axis rule about the turret's centre of mass S_v, and the three motions (vertical, pitch,
    tilt) are about S_v as in the paper.
    """

    azimuth: float = q(0.0, "rad", "psi_pv, scenario setting (fixed after target lock, paper §1)")
    elevation: float = q(0.5, "rad", "theta_pv, scenario setting (fixed after target lock, paper §1)", ge=0, le=1.4)
    platform_mass: float = q(
        315.0,
        "kg",
        "m_pl; calibrated within 200-500 kg (sources.md §4), first 350",
        gt=0,
    )
    platform_inertia: list[Positive] = qv(
        [49.9, 58.2, 79.0],
        "kg m^2",
        "principal I_pl about x', y', z'; calibrated within 0.5-2 x the first (60, 70, 95) (sources.md §4)",
    )
    platform_radius: float = q(0.7, "m", "estimate: visual disc", gt=0)
    platform_com_height: float = q(
        0.389,
        "m",
        "platform CoM above the turret elements' upper ends; calibrated within 0.05-0.4 m (sources.md §4), first 0.15",
        gt=0,
    )
    rail_pivot_height: float = q(
        0.262,
        "m",
        "elevation trunnion above the platform CoM; calibrated within 0.2-0.8 m (sources.md §4), first 0.45",
        gt=0,
    )
    rail_guide_mass: float = q(
        267.0,
        "kg",
        "m_pr; calibrated within 150-400 kg (sources.md §4), first 250",
        gt=0,
    )
    rail_guide_inertia: list[Positive] = qv(
        [35.0, 55.0, 55.0], "kg m^2", "estimate: principal I_pr about the rail axes (x along the rails)"
    )
    rail_guide_com: list[float] = qv([0.15, 0.0, 0.0], "m", "estimate: CoM of the rails from the trunnion, rail frame")
    rail_guide_size: list[float] = qv([1.7, 0.75, 0.5], "m", "estimate: visual box around the four rails")
    mount_half_length: float = q(
        0.375,
        "m",
        "a; calibrated within 0.3-0.7 m (sources.md §4), first 0.5",
        gt=0,
    )
    mount_half_width: float = q(
        0.275,
        "m",
        "b; calibrated within 0.2-0.6 m (sources.md §4), before 0.37 (box estimate 0.45)",
        gt=0,
    )
    mount_length: float = q(0.2, "m", "estimate: free length of each element (vertical)", gt=0)
    mount_stiffness: list[Positive] = qv(
        [1.5e6] * 4,
        "N/m",
        "k_w21..k_w24; calibrated within 1e5-5e6 N/m (sources.md §4), before 1.25e6 (box estimate 1e6)",
        n=4,
    )
    mount_damping: list[NonNegative] = qv(
        [321.0] * 4,
        "N s/m",
        "c_w21..c_w24, zeta = c/sqrt(k m) = 0.0105; calibrated within zeta 0.01-0.2 (sources.md §4), before 406",
        n=4,
    )
    tgp_position: list[float] = qv(
        [0.0, 0.0, 0.0],
        "m",
        "estimate: the gyro platform's centre of rotation in the turret frame, from S_v (option; at S_v, where "
        "every run so far had it)",
    )


class Missiles(Section):
    """Four missiles on the rails, two each side of the symmetry plane, one above the other (paper §1)."""

    mass: float = q(10.5, "kg", "R: Grom missile (sources.md §5)", gt=0)
    length: float = q(1.59, "m", "R: Grom missile (sources.md §5)", gt=0)
    diameter: float = q(0.072, "m", "R: Grom missile (sources.md §5)", gt=0)
    rail_length: float = q(1.5, "m", "D: launch stroke (sources.md §5)", gt=0)
    rail_offset_y: float = q(0.25, "m", "estimate: rails at y = +-offset from the symmetry plane", gt=0)
    rail_offset_z: float = q(0.15, "m", "estimate: upper/lower rail at z = +-offset in the rail frame", gt=0)
    rear_x: float = q(-0.6, "m", "estimate: missile's rear end at rest, rail frame, from the trunnion")
    latch_timeconst: float = q(0.005, "s", "estimate: stiffness of the latch constraint (>= 2 timesteps)", gt=0)
    # The salvo (soft launch, see gyromj.salvo). Missiles: 1 upper left, 2 lower left, 3 upper right,
    # 4 lower right (left = +y).
    launch_count: int = q(0, "-", "scenario setting: missiles fired (0: no salvo)", ge=0, le=4)
    first_launch: float = q(2.0, "s", "scenario setting: time of the first latch release", ge=0)
    launch_interval: float = q(1.5, "s", "D: 1.5 s between launches (sources.md §5, an assumption)", gt=0)
    launch_order: list[int] = qv([1, 4, 2, 3], "-", "estimate: alternate sides, diagonals first", n=4)
    thrust: float = q(2744.0, "N", "D: 10.5 kg to 28 m/s over 1.5 m, 261 m/s^2 (sources.md §5)", gt=0)
    thrust_rise_time: float = q(0.005, "s", "estimate: ejection-motor ignition, linear rise", ge=0)
    burn_time: float = q(0.15, "s", "estimate: the ejection motor burns out after the missile leaves the rail", gt=0)
    rail_friction: float = q(0.15, "-", "D: rail friction coefficient mu, 0.1-0.2 (sources.md §5)", ge=0, le=1)
    blast_fraction: float = q(
        0.0, "-", "D: exhaust force on the rail guide as a fraction of thrust, 0.1-0.3 (sources.md §5)", ge=0, le=1
    )
    blast_duration: float = q(0.1, "s", "D: duration of the exhaust impingement, ~0.1 s (sources.md §5)", gt=0)


# --------------------------------------------------------------------------------------------------
# Three-axis gyro platform and its gyroscopes
# --------------------------------------------------------------------------------------------------


class Gyro(Section):
    """One two-axis gimballed gyroscope: rotor, inner frame (housing), outer frame, torquers, spin motor."""

    rotor_mass: float = q(0.5, "kg", "D: solid disc, r = 30 mm (sources.md §2)", gt=0)
    rotor_polar_inertia: float = q(2.25e-4, "kg m^2", "D: J_go = m r^2 / 2 (sources.md §2)", gt=0)
    rotor_equatorial_inertia: float = q(1.2e-4, "kg m^2", "D: J_gk = m r^2 / 4 + m h^2 / 12 (sources.md §2)", gt=0)
    rotor_radius: float = q(0.03, "m", "D: sources.md §2 (visual)", gt=0)
    spin_rate: float = q(SPIN_400_HZ, "rad/s", "D: n_g, 24 000 rpm, 2-pole motor on 400 Hz (sources.md §2)", gt=0)
    inner_frame_mass: float = q(0.25, "kg", "D: housing 0.2-0.3 kg (sources.md §2)", gt=0)
    inner_frame_inertia: list[Positive] = qv([2.0e-4] * 3, "kg m^2", "D: 1e-4 - 3e-4 (sources.md §2)")
    outer_frame_mass: float = q(0.3, "kg", "D: sources.md §2", gt=0)
    outer_frame_inertia: list[Positive] = qv([3.5e-4] * 3, "kg m^2", "D: 3e-4 - 4e-4 (sources.md §2)")
    gimbal_damping: float = q(1.0e-3, "N m s/rad", "D: gimbal-bearing viscous damping (sources.md §2)", ge=0)
    gimbal_friction: float = q(1.0e-4, "N m", "estimate: Coulomb bearing friction, 1/5000 of the torquer limit", ge=0)
    gimbal_range: float = q(0.35, "rad", "estimate: stops at +-20 deg", gt=0, le=1.5)
    torquer_limit: float = q(0.5, "N m", "V: Koruba group's gyro torque limit (sources.md §2)", gt=0)
    spin_motor_gain: float = q(5.0e-3, "N m s/rad", "estimate: speed loop, time constant J_go/gain = 45 ms", gt=0)
    spin_motor_limit: float = q(0.05, "N m", "estimate: small hysteresis motor", gt=0)


class Platform(Section):
    """The three-axis gyro platform (TGP): outer frame (yaw), inner frame (pitch), platform (roll)."""

    mount: Literal["pedestal", "turret"] = q("pedestal", "-", "P: on the pedestal (paper §3); turret as an option")
    outer_frame_mass: float = q(5.0, "kg", "D: 4-6 kg (sources.md §3)", gt=0)
    outer_frame_inertia: list[Positive] = qv([0.18, 0.18, 0.22], "kg m^2", "D: 0.12-0.25 (sources.md §3)")
    inner_frame_mass: float = q(3.5, "kg", "D: 3-4 kg (sources.md §3)", gt=0)
    inner_frame_inertia: list[Positive] = qv([0.10, 0.09, 0.12], "kg m^2", "D: 0.08-0.12 (sources.md §3)")
    mass: float = q(8.0, "kg", "D: platform deck with sensors (sources.md §3)", gt=0)
    inertia: list[Positive] = qv([0.06, 0.06, 0.10], "kg m^2", "D: box estimate (sources.md §3)")
    imbalance: float = q(2.0e-3, "m", "estimate: l_p, platform CoM below the centre of rotation", ge=0)
    payload_mass: float = q(10.0, "kg", "estimate: the instrument payload ('independent observation base')", gt=0)
    payload_inertia: list[Positive] = qv([0.071, 0.071, 0.104], "kg m^2", "D: 0.25 x 0.25 x 0.15 m box of 10 kg")
    payload_position: list[float] = qv([0.0, 0.0, 0.0], "m", "estimate: balanced, CoM at the centre of rotation")
    gyro1_position: list[float] = qv([0.0, 0.09, 0.0], "m", "estimate: gyro 1 centre, platform frame (|.| = l_g1p)")
    gyro2_position: list[float] = qv([0.0, -0.09, 0.0], "m", "estimate: gyro 2 centre, platform frame (|.| = l_g2p)")
    bearing_damping: float = q(0.05, "N m s/rad", "D: platform-bearing viscous damping (sources.md §3)", ge=0)
    bearing_friction: float = q(0.1, "N m", "D: M_r, bearing and cable friction 0.1-1 N m (sources.md §3)", ge=0)
    tilt_range: float = q(0.5, "rad", "estimate: pitch and roll stops at +-29 deg; yaw is unlimited", gt=0, le=1.5)
    motor_limit: float = q(5.0, "N m", "D: platform unloading motor +-5 N m (sources.md §3)", gt=0)
    initial_angles: list[float] = qv(
        [0.0, 0.0, 0.0],
        "rad",
        "scenario setting: inertial yaw, pitch, roll at t = 0 (the gimbals turn to it on the static pose)",
    )


# --------------------------------------------------------------------------------------------------
# Kinematic excitation of the pedestal
# --------------------------------------------------------------------------------------------------


class Excitation(Section):
    """Prescribed pedestal motion (the paper's kinematic excitation, Figs. 17-18).

    With kind = "pedestal" the vehicle, the turret (rigid on the pedestal) and the missiles are held and
    the pedestal's pitch and tilt follow either a recording of the pedestal's inertial motion (source =
    "recorded", e.g. from launcher-vibration) or band-limited random angular accelerations: sums of
    sinusoids of random frequency in the band and random phase (from the seed), scaled to the stated
    standard deviations. The pedestal is driven by inverse dynamics with a stiff correction, once per control
    period; the summary reports the standard deviations it actually reached.
    """

    kind: Literal["none", "pedestal"] = q("none", "-", "none, or the prescribed random pedestal motion")
    source: Literal["synthetic", "recorded"] = q(
        "synthetic",
        "-",
        "random sinusoids (below), or a recording of the pedestal's motion (`gyromj run --record-pedestal`)",
    )
    recording: str = q("", "-", "the recording (.npz; in a scenario file: relative to its folder)")
    recording_start: float = q(1.0, "s", "where in the recording the replay starts", ge=0)
    scale: float = q(1.0, "-", "factor on the whole prescribed motion (gyromj compare's amplitude)", ge=0)
    pitch_acc_std: float = q(11.5348, "rad/s^2", "P: the paper's pedestal pitch figure (§3)", ge=0)
    tilt_acc_std: float = q(7.9355, "rad/s^2", "P: the paper's pedestal tilt figure (§3)", ge=0)
    band: list[Positive] = qv(
        [4.0, 16.0], "Hz", "estimate: the mount and wheel-hop band (sources.md §4, 8-15 Hz) widened", n=2
    )
    components: int = q(40, "-", "sinusoids per axis", ge=1, le=1000)
    tracking_frequency: float = q(
        5.0, "Hz", "bandwidth of the drive's correction of angle drift (slow: drift only)", gt=0
    )


# --------------------------------------------------------------------------------------------------
# Control
# --------------------------------------------------------------------------------------------------


class Control(Section):
    """Programmed (inverse-dynamics) control plus LQR correction of the seven correction motors.

    The x_max of the paper's weight rule (5.7), q_ii = 1/(2 x_i,max), are the largest excursions the
    design expects of each state; u_max are the motors' limits (platform.motor_limit, gyro.torquer_limit).
    """

    mode: Literal["none", "feedforward", "correction", "both"] = q(
        "none", "-", "none, programmed control only, LQR correction only, or both (u = u_p + u_k)"
    )
    design: Literal["discrete", "continuous", "paper"] = q(
        "discrete", "-", "LQR on the ZOH discretisation (default), continuous CARE, or the paper's (5.6)"
    )
    weights: str = q(
        "initial",
        "-",
        "initial (rule 5.7), optimized (SCENARIO.weights.toml from `gyromj tune`), or a weights file (in a "
        "scenario file: relative to its folder)",
    )
    gyro_angle_max: float = q(0.35, "rad", "x_max of the gyro gimbal angles: their stops (gyro.gimbal_range)", gt=0)
    gyro_rate_max: float = q(
        1.0, "rad/s", "x_max of the gyro gimbal rates: about the precession rate at the torquer limit, M/H", gt=0
    )
    platform_angle_max: float = q(
        0.05, "rad", "x_max of the platform attitude: the 0.035 rad release offset of the paper's Figs. 13-14", gt=0
    )
    platform_rate_max: float = q(0.5, "rad/s", "x_max of the platform rates: estimate, 10 x the cone's rate", gt=0)
    reference: Literal["hold", "cone"] = q("hold", "-", "desired platform motion: hold level, or the conical scan")
    cone_half_angle: float = q(0.05, "rad", "P: conical scan, paper Figs. 19-20 (half-angle of the cone)", gt=0)
    cone_frequency: float = q(0.5, "Hz", "conical scan frequency", gt=0)
    model_inertia_error: float = q(
        0.0, "-", "relative error of every inertia in the controller's model (0.1: 10 % too large)", gt=-0.9, lt=10
    )
    friction_feedforward: bool = q(
        True, "-", "programmed control includes the bearings' Coulomb friction along the desired relative motion"
    )
    friction_velocity: float = q(
        1e-3, "rad/s", "estimate: relative rate below which that friction term is smoothed (tanh)", gt=0
    )
    angle_noise: float = q(0.0, "rad", "the ideal angle sensors' white noise, 1 sigma (state_source ideal only)", ge=0)
    rate_noise: float = q(0.0, "rad/s", "the ideal rate sensors' white noise, 1 sigma (state_source ideal only)", ge=0)
    angle_bias: float = q(0.0, "rad", "constant bias of every ideal angle sensor (state_source ideal only)")
    rate_bias: float = q(0.0, "rad/s", "constant bias of every ideal rate sensor (state_source ideal only)")
    state_source: Literal["ideal", "sensors", "estimator"] = q(
        "ideal",
        "-",
        "the state the controller uses: the scene's ideal sensors, the realisable sensors ([sensors]) as read, "
        "or a Kalman filter on them",
    )


# --------------------------------------------------------------------------------------------------
# Realisable sensors (control.state_source = "sensors" or "estimator")
# --------------------------------------------------------------------------------------------------

DEG_PER_H = math.pi / 180.0 / 3600.0  # 1 deg/h in rad/s
# Rate-gyro grades, 1 sigma (V: sources.md §10): angle random walk [rad/s^0.5] (datasheet deg/sqrt(h) x
# pi/180/60) and in-run bias [rad/s]; the accelerometer's bias [m/s^2] and velocity random walk [m/s^1.5].
SENSOR_GRADES: dict[str, dict[str, float]] = {
    # Honeywell HG1700 (ring-laser tactical IMU): 0.125 deg/sqrt(h), 1 deg/h; 1 mg, 0.065 ft/s/sqrt(h)
    "tactical": {
        "arw": 0.125 * math.pi / 180.0 / 60.0,
        "bias": 1.0 * DEG_PER_H,
        "accel_bias": 1e-3 * 9.80665,
        "vrw": 0.065 * 0.3048 / 60.0,
    },
    # Honeywell HG9900 (navigation-grade IMU): 0.002 deg/sqrt(h), 0.0035 deg/h; 25 micro-g
    "navigation": {
        "arw": 0.002 * math.pi / 180.0 / 60.0,
        "bias": 0.0035 * DEG_PER_H,
        "accel_bias": 25e-6 * 9.80665,
        "vrw": 0.0,
    },
    # no bias, no noise: the realisable loop with perfect instruments (tests, and the estimator's floor)
    "perfect": {"arw": 0.0, "bias": 0.0, "accel_bias": 0.0, "vrw": 0.0},
}
# The rows the estimator can be given (gyromj.controllers.estimator).
SENSOR_SETS = ("pickoffs", "encoders", "platform_rate")


class Sensors(Section):
    """What a real gyro platform measures, and the estimator's noise model (sources.md §10). Used only with
    control.state_source = "sensors" or "estimator" (``measure`` and the torque noises by the estimator).

    Pick-offs on the gyro gimbals and encoders on the platform's frames read angles through a resolver
    and a resolver-to-digital converter (quantised to its resolution, plus white noise); rate gyros on
    the platform and on the base (the mount's IMU) have the grade's angle random walk and a bias drawn
    once per run from the seed; the base's accelerometer its bias and velocity random walk. Every reading
    reaches the computer ``delay`` late (MuJoCo's sensor delay).
    """

    grade: Literal["tactical", "navigation", "perfect"] = q(
        "tactical", "-", "estimate: the platform's rate gyros, of this grade (the grades V: sources.md §10)"
    )
    base_grade: Literal["tactical", "navigation", "perfect"] = q(
        "navigation",
        "-",
        "estimate: the base IMU (rate gyros, accelerometer), the vehicle's navigation unit (sources.md §10)",
    )
    pickoff_resolution: float = q(
        2 * math.pi / 2**16,
        "rad",
        "V: gimbal pick-offs, a resolver read by a 16-bit resolver-to-digital converter (sources.md §10); 0: none",
        ge=0,
        le=0.01,
    )
    pickoff_noise: float = q(2.0e-5, "rad", "estimate: white noise of a pick-off reading, 1 sigma", ge=0, le=0.01)
    encoder_resolution: float = q(
        2 * math.pi / 2**16, "rad", "V: the platform frames' encoders, as the pick-offs (sources.md §10)", ge=0, le=0.01
    )
    delay: float = q(
        1.0e-3,
        "s",
        "estimate: sensing and computation take one control period (whole control periods, 0 to 0.02 s)",
        ge=0,
        le=0.02,
    )
    measure: list[Literal["pickoffs", "encoders", "platform_rate"]] = Field(
        default_factory=lambda: list(SENSOR_SETS),
        description="the measurements the estimator uses (pickoffs, encoders with the base IMU, platform_rate)",
        json_schema_extra={"unit": "-"},
        min_length=1,
        max_length=3,
    )
    platform_torque_noise: float = q(
        0.1, "N m", "estimate: the estimator's unmodelled torque on each platform axis (the bearings' M_r)", gt=0
    )
    gyro_torque_noise: float = q(
        1.0e-3, "N m", "estimate: the estimator's unmodelled torque on each gyro gimbal (10 x its friction)", gt=0
    )


# --------------------------------------------------------------------------------------------------
# Statistics of a run
# --------------------------------------------------------------------------------------------------


class Study(Section):
    """How the run's statistics are taken (gyromj.statistics), and the companion runs behind them."""

    seeds: int = q(1, "-", "runs on seeds seed, seed+1, ...; launcher figures are their mean and spread", ge=1, le=64)
    control_off_baseline: bool = q(False, "-", "also run the same seed with control.mode = none (isolation)")
    accel_lowpass: float = q(
        100.0, "Hz", "P-like: launcher accelerations low-passed here (4th-order Butterworth)", gt=0
    )
    window_before: float = q(1.0, "s", "launcher statistics start this long before the first launch", ge=0)
    window_after: float = q(2.0, "s", "and end this long after the last launch", ge=0)
    welch_segment: float = q(
        1.0, "s", "Welch segment of the isolation spectra (1 Hz resolution), Hann, 50 % overlap", gt=0
    )


# --------------------------------------------------------------------------------------------------
# Simulation settings
# --------------------------------------------------------------------------------------------------


class Sim(Section):
    """Integrator, physics step and control period."""

    integrator: Literal["RK4", "implicit"] = q(
        "RK4", "-", "X: Euler and implicitfast diverge on gimballed rotors (sources.md §8)"
    )
    # ge=1e-6: below it one simulated second is over a million steps (hours of wall time)
    timestep: float = q(
        1.0e-3 / 6,
        "s",
        "X: the largest of `gyromj accuracy`'s ladder holding every gate (sources.md §8)",
        ge=1e-6,
        le=1e-2,
    )
    ctrl_dt: float = q(1.0e-3, "s", "control period, a whole multiple of the timestep (zero-order hold)", gt=0)
    progress: bool = q(True, "-", "show progress on stderr for runs longer than a few seconds of wall time")
