"""The salvo: latch release, thrust on the missile alone, and a launcher unloaded once a missile has gone."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import gyromj
from gyromj.model import build
from gyromj.names import MISSILES, VEHICLE_JOINTS
from gyromj.study import run

from helpers import scenario

G = 9.81
FAST = ["sim.integrator='implicit'", "sim.timestep=0.001", "sim.ctrl_dt=0.001", "sim.progress=false"]


def launch_once(*overrides: str) -> tuple[dict, object]:
    s = scenario("fixed_base=true", "missiles.launch_count=1", "missiles.first_launch=0.05", "duration=0.3", *overrides)
    result = run(s)
    (launch,) = result.summary.to_dict()["launches"]
    return launch, s


def test_exit_speed_is_thrust_impulse_over_mass_on_a_rigid_launcher():
    # Level rails: only the rail friction (mu g over about 0.1 s) separates the exit speed from J / m.
    launch, s = launch_once("turret.elevation=0.0")
    assert launch["exit_time_s"] is not None
    ideal = launch["thrust_impulse_n_s"] / s.missiles.mass
    assert launch["exit_speed_m_s"] == pytest.approx(ideal, rel=0.02)  # measured 0.58 % below: the friction
    # Raised rails at the default elevation: the losses are gravity's and friction's components along
    # the rail over the time on the rail, mu N with N = m g cos(theta).
    launch, s = launch_once()
    theta, mu = s.turret.elevation, s.missiles.rail_friction
    on_rail = launch["exit_time_s"] - launch["release_time_s"]
    expected = launch["thrust_impulse_n_s"] / s.missiles.mass - G * (math.sin(theta) + mu * math.cos(theta)) * on_rail
    # the momentum balance along the rail, step by step: round-off only (measured 4e-15)
    assert launch["exit_speed_m_s"] == pytest.approx(expected, rel=1e-9)


def test_latched_missiles_stay_and_only_the_fired_one_leaves():
    s = scenario("fixed_base=true", "missiles.launch_count=1", "missiles.first_launch=0.05", "duration=0.3")
    scene = gyromj.build(s)
    m = scene.model
    qadr = {name: m.joint(f"{name}_rail").qposadr[0] for name in MISSILES}
    start = scene.make_data().qpos.copy()
    travel = {name: [] for name in MISSILES}

    def watch(sc, d):
        for name, adr in qadr.items():
            travel[name].append(d.qpos[adr] - start[adr])

    result = run(s, scene=scene, observers=[watch])
    (launch,) = result.summary.to_dict()["launches"]
    fired = f"missile_{s.missiles.launch_order[0]}"
    assert launch["missile"] == fired and launch["state"] == "gone"
    assert max(travel[fired]) >= s.missiles.rail_length  # it ran the whole rail
    for name in set(MISSILES) - {fired}:
        # held by its latch (a soft equality) from the equilibrium it starts at, on a fixed base: nothing
        # loads it further; measured 7e-15 m (round-off), 1e-10 m leaves room for round-off only
        assert np.abs(travel[name]).max() < 1e-10, name
    # the rail length over the mean speed: the stroke took about 2 L / v_exit (uniform acceleration; 10 %
    # for the thrust's rise time and the friction: measured 2.5 %)
    on_rail = launch["exit_time_s"] - launch["release_time_s"]
    assert on_rail == pytest.approx(2 * s.missiles.rail_length / launch["exit_speed_m_s"], rel=0.1)


LOWER_END = {"pedestal": "vehicle_pedestal_mount", "turret": "pedestal_turret_mount"}


def vertical_mount_load(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> float:
    """Sum of the vertical components of the four elements' forces on ``body`` (spring + damper) [N]."""
    total = 0.0
    for i in range(1, 5):
        tendon = model.tendon(f"{body}_mount_{i}").id
        stretch = data.ten_length[tendon] - model.tendon_lengthspring[tendon, 0]
        tension = -model.tendon_stiffness[tendon] * stretch - model.tendon_damping[tendon] * data.ten_velocity[tendon]
        lower = data.site(f"{LOWER_END[body]}_{i}").xpos
        upper = data.site(f"{body}_mount_{i}").xpos
        direction = (upper - lower) / np.linalg.norm(upper - lower)
        total += tension * direction[2]  # pushes the upper body along the element
    return float(total)


def test_mount_load_drops_by_the_missile_weight_when_it_leaves():
    # Vehicle held, mounts damped near critically so that the launcher settles within the run; the load
    # is the elements' forces averaged over the last 0.5 s, before the launch and after the exit.
    s = scenario(
        *FAST,
        "missiles.launch_count=1",
        "missiles.first_launch=1.0",
        "duration=4.0",
        "pedestal.mount_damping=[12000, 12000, 12000, 12000]",
        "turret.mount_damping=[40000, 40000, 40000, 40000]",
        "control.mode='none'",
    )
    scene = build(s, lock=VEHICLE_JOINTS)
    loads: dict[str, list[float]] = {"pedestal": [], "turret": []}
    before: dict[str, float] = {}

    def observe(sc, d):
        if abs(d.time - 0.999) < 5e-4:
            for body in loads:
                before[body] = float(np.mean(loads[body][-500:]))
        for body in loads:
            loads[body].append(vertical_mount_load(sc.model, d, body))

    result = run(s, scene=scene, observers=[observe])
    (launch,) = result.summary.to_dict()["launches"]
    assert launch["exit_time_s"] is not None
    weight = s.missiles.mass * G
    for body in loads:
        after = float(np.mean(loads[body][-500:]))
        # static balance before and after: measured 2.3e-7 off the weight (what motion is left); 2e-6 is 9x
        assert before[body] - after == pytest.approx(weight, rel=2e-6), body


def test_model_is_restored_after_a_salvo():
    s = scenario(*FAST, "missiles.launch_count=4", "missiles.first_launch=0.05", "missiles.launch_interval=0.2")
    s = s.model_copy(update={"duration": 1.2, "fixed_base": True})
    scene = build(s)
    mass = scene.model.body_mass.copy()
    result = run(s, scene=scene)
    assert all(launch["exit_time_s"] is not None for launch in result.summary.to_dict()["launches"])
    assert np.array_equal(scene.model.body_mass, mass)
    assert sorted(launch["missile"] for launch in result.summary.to_dict()["launches"]) == sorted(MISSILES)


@pytest.mark.parametrize(
    "override, message",
    [
        ("missiles.launch_order=[1, 1, 2, 3]", "missiles.launch_order must list the missiles 1, 2, 3, 4"),
        ("missiles.launch_count=5", "missiles.launch_count"),
        ("missiles.rail_friction=-0.1", "missiles.rail_friction"),
    ],
)
def test_bad_salvo_settings_name_the_field(override, message):
    from gyromj.scenario import ConfigError

    with pytest.raises(ConfigError, match=message):
        scenario(override)
