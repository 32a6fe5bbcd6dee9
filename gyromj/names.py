"""The scene's names, in one place: joints, motors, missiles and corners (no MuJoCo needed to read them).

The MJCF files (``gyromj/mjcf/``) define these names; the run loop, the controller, the statistics and the logs
resolve them to addresses once, through the compiled model.
"""

DEFAULT_SCENARIO = "battlefield"
OPERATING_POINT = "operating_point"  # the named keyframe: static equilibrium, rotors at n_g

CORNERS = ("fl", "fr", "rl", "rr")
# Mount elements 1..4: front left, front right, rear right, rear left (signs of x and y).
MOUNT_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0))
PLATFORM_JOINTS = ("platform_yaw", "platform_pitch", "platform_roll")
GYRO_GIMBALS = ("gyro1_outer", "gyro1_inner", "gyro2_outer", "gyro2_inner")
SPIN_JOINTS = ("gyro1_spin", "gyro2_spin")
# The seven correction motors (paper: M_kp1..3 and the gyro torquers M_kg), in this order everywhere.
CORRECTION_MOTORS = (*PLATFORM_JOINTS, *GYRO_GIMBALS)
MISSILES = ("missile_1", "missile_2", "missile_3", "missile_4")
VEHICLE_JOINTS = ("vehicle_heave", "vehicle_pitch", "vehicle_roll", *(f"suspension_{c}" for c in CORNERS))
# Every joint of the launcher: solved for the static equilibrium of the operating point (the missiles
# settle on their soft latches), and held still by a scenario's fixed_base.
LAUNCHER_JOINTS = (
    *VEHICLE_JOINTS,
    "pedestal_z",
    "pedestal_pitch",
    "pedestal_tilt",
    "turret_z",
    "turret_pitch",
    "turret_tilt",
    *(f"{m}_rail" for m in MISSILES),
)
# Held still while the pedestal's pitch and tilt are driven (excitation.kind = "pedestal").
EXCITATION_HELD = tuple(j for j in LAUNCHER_JOINTS if j not in ("pedestal_pitch", "pedestal_tilt"))
# Joints whose peak angle the summary reports (when present in the model).
PEAK_ANGLE_JOINTS = (
    *PLATFORM_JOINTS,
    *GYRO_GIMBALS,
    "vehicle_pitch",
    "vehicle_roll",
    "pedestal_pitch",
    "pedestal_tilt",
    "turret_pitch",
    "turret_tilt",
)
