"""Scenarios: TOML files (bundled or any path) validated on load into one frozen tree.

A scenario file has top-level ``name``, ``description``, ``duration`` and ``seed`` and one table per
section of the parameter set (``[pedestal]``, ``[gyro1]``, ``[sim]`` ...). Anything it leaves out takes
the default of ``gyromj.parameters``. ``--set key=value`` overrides any field by its dotted path.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field, ValidationError, model_validator

from gyromj.arguments import not_a_file
from gyromj.errors import ArgumentTypeError, ConfigError, echo
from gyromj.names import DEFAULT_SCENARIO
from gyromj.parameters import (
    Control,
    Excitation,
    Gyro,
    Missiles,
    Pedestal,
    Platform,
    Road,
    Section,
    Sensors,
    Sim,
    Study,
    Turret,
    Vehicle,
    q,
)

MAX_ROAD_SAMPLES = 2e7  # 2 tracks of doubles and their spectra: about 1 GB at the limit
MIN_WELCH_SAMPLES, MAX_WELCH_SAMPLES = 16, 1e6
MAX_EXCITATION_SAMPLES = 5e7  # doubles: 400 MB at the limit


# A scenario's name names files: what it may hold, and the pattern that says so.
NAME_RULE = "1 to 64 letters, digits, '-', '_' and '.', starting with a letter or digit"
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"


# The largest seed numpy's generators (and scipy's searches) take
SEED_MAX = 2**32 - 1


class Scenario(Section):
    """A complete, validated run description."""

    name: str = q("unnamed", "-", f"scenario name: {NAME_RULE} (it names files)", pattern=NAME_PATTERN)
    description: str = q("", "-", "one line shown by `gyromj scenarios`")
    duration: float = q(2.0, "s", "simulated time", gt=0)
    seed: int = q(0, "-", "seed of every random choice in the run (numpy's generators take 0 to 2**32 - 1)", ge=0,
                  le=SEED_MAX)  # fmt: skip
    fixed_base: bool = q(False, "-", "hold the whole launcher still (the gyro platform on a fixed base)")
    sim: Sim = Field(default_factory=Sim)
    road: Road = Field(default_factory=Road)
    vehicle: Vehicle = Field(default_factory=Vehicle)
    pedestal: Pedestal = Field(default_factory=Pedestal)
    turret: Turret = Field(default_factory=Turret)
    missiles: Missiles = Field(default_factory=Missiles)
    platform: Platform = Field(default_factory=Platform)
    gyro1: Gyro = Field(default_factory=Gyro)
    gyro2: Gyro = Field(default_factory=Gyro)
    control: Control = Field(default_factory=Control)
    sensors: Sensors = Field(default_factory=Sensors)
    excitation: Excitation = Field(default_factory=Excitation)
    study: Study = Field(default_factory=Study)

    @model_validator(mode="after")
    def _control_period_is_whole_multiple(self) -> Scenario:
        ratio = self.sim.ctrl_dt / self.sim.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"sim.ctrl_dt must be a whole multiple of sim.timestep ({self.sim.timestep:g} s), "
                f"got {self.sim.ctrl_dt:g} s (ratio {ratio:.6g})"
            )
        return self

    @model_validator(mode="after")
    def _sensor_delay_is_whole_periods(self) -> Scenario:
        periods = self.sensors.delay / self.sim.ctrl_dt
        used = self.control.state_source != "ideal"  # the ideal sensors have no delay
        if used and abs(periods - round(periods)) > 1e-9 * max(periods, 1.0):
            raise ValueError(  # both fields before "must": either one, given by --set, is named as given
                f"sensors.delay (with sim.ctrl_dt = {self.sim.ctrl_dt!r} s) must be a whole number of control "
                f"periods, got {self.sensors.delay!r} s"
            )
        if len(set(self.sensors.measure)) != len(self.sensors.measure):
            raise ValueError(f"sensors.measure must name each measurement once, got {self.sensors.measure}")
        return self

    @model_validator(mode="after")
    def _weights_are_named_or_a_file(self) -> Scenario:
        # checked whether or not the mode designs an LQR, so that a misspelt name never passes silently
        w = self.control.weights
        if w not in ("initial", "optimized") and not w.endswith(".toml"):
            raise ValueError(
                f"control.weights must be initial, optimized or the path of a weights file (.toml), got {w!r}"
            )
        return self

    @model_validator(mode="after")
    def _band_is_ordered(self) -> Scenario:
        for key, (low, high) in (("excitation.band", self.excitation.band), ("road.band", self.road.band)):
            if not low < high:
                raise ValueError(f"{key} must be [low, high] with low < high, got {[low, high]}")
        return self

    @model_validator(mode="after")
    def _launch_order_is_a_permutation(self) -> Scenario:
        if sorted(self.missiles.launch_order) != [1, 2, 3, 4]:
            raise ValueError(
                f"missiles.launch_order must list the missiles 1, 2, 3, 4 once each, got {self.missiles.launch_order}"
            )
        return self

    @model_validator(mode="after")
    def _companion_seeds_are_seeds(self) -> Scenario:  # (the companions on seed+1 ... failed, the run exit 0)
        if self.seed + self.study.seeds - 1 > SEED_MAX:
            raise ValueError(
                f"seed + study.seeds - 1 must be at most {SEED_MAX} (the companions run on seed+1 ...), got "
                f"{self.seed} + {self.study.seeds} - 1"
            )
        return self

    @model_validator(mode="after")
    def _sizes_fit_in_memory(self) -> Scenario:
        # Arrays sized by the parameters, refused here rather than failing with a MemoryError later.
        samples = self.road.length / self.road.resolution
        if self.road.profile == "iso8608" and samples > MAX_ROAD_SAMPLES:
            raise ValueError(
                f"road.length / road.resolution must be at most {MAX_ROAD_SAMPLES:.0e} samples (the road's grid), "
                f"got {self.road.length:g} / {self.road.resolution:g} = {samples:.3g}"
            )
        segment = self.study.welch_segment / self.sim.ctrl_dt
        if not MIN_WELCH_SAMPLES <= segment <= MAX_WELCH_SAMPLES:
            raise ValueError(
                f"study.welch_segment must span {MIN_WELCH_SAMPLES} to {MAX_WELCH_SAMPLES:.0e} control periods "
                f"(sim.ctrl_dt = {self.sim.ctrl_dt:g} s), got {self.study.welch_segment:g} s = {segment:.3g}"
            )
        if self.excitation.kind == "pedestal":
            size = self.excitation.components * self.duration / self.sim.ctrl_dt
            if size > MAX_EXCITATION_SAMPLES:
                raise ValueError(
                    f"excitation.components x duration / sim.ctrl_dt must be at most {MAX_EXCITATION_SAMPLES:.0e} "
                    f"(the synthetic excitation's table), got {size:.3g}"
                )
        return self

    @property
    def launch_times(self) -> list[float]:
        """Latch-release times of the salvo [s], in launch order."""
        m = self.missiles
        return [m.first_launch + k * m.launch_interval for k in range(m.launch_count)]

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control period."""
        return round(self.sim.ctrl_dt / self.sim.timestep)

    def flat(self) -> dict[str, Any]:
        """The full resolved parameter set as {dotted.key: value}."""
        return _flatten(self.model_dump(by_alias=True))


@dataclass(frozen=True)
class BundledScenario:
    name: str
    description: str
    path: Path


def scenario_dir() -> Path:
    """The folder of the bundled scenarios (and their tuned weights)."""
    return Path(str(resources.files("gyromj") / "scenarios"))


def bundled_scenarios() -> list[BundledScenario]:
    """The scenarios shipped with the package, sorted by name."""
    found = []
    for path in sorted(scenario_dir().glob("*.toml")):
        if path.name.endswith(".weights.toml"):
            continue  # the tuner's optimized weights, not a scenario
        raw = tomllib.loads(path.read_text())
        found.append(BundledScenario(path.stem, str(raw.get("description", "")), path))
    return found


def _bundled_names() -> set[str]:  # the bundled scenarios' names, from their files
    return {p.stem for p in scenario_dir().glob("*.toml") if not p.name.endswith(".weights.toml")}


def resolve_path(name_or_path: str) -> Path:
    """A bundled scenario's name, or the path of a TOML file."""
    candidate = Path(name_or_path)
    if candidate.suffix != ".toml" and os.sep not in name_or_path and name_or_path in _bundled_names():
        return scenario_dir() / f"{name_or_path}.toml"  # a bundled name, whatever the current folder holds
    try:
        present = candidate.exists()
    except OSError as exc:  # "File name too long" and the like: no such scenario either way
        raise ConfigError(f"scenario {echo(name_or_path)!r} cannot be looked up as a file ({exc.strerror})") from None
    if candidate.suffix == ".toml" or present:
        if why := not_a_file(candidate):
            raise ConfigError(f"scenario file {echo(name_or_path)!r} {why}")
        return candidate
    bundled = {b.name: b.path for b in bundled_scenarios()}
    if name_or_path not in bundled:
        raise ConfigError(
            f"unknown scenario {name_or_path!r}: bundled scenarios are {', '.join(sorted(bundled))}, "
            "or give the path of a .toml file"
        )
    return bundled[name_or_path]


def load(
    name_or_path: str = DEFAULT_SCENARIO,
    overrides: list[str] | tuple[str, ...] = (),
    labels: dict[str, str] | None = None,
) -> Scenario:
    """Load, override and validate a scenario; raise ConfigError with one clear line on bad input.
    labels: how to name an override in a message (``{"duration=3": "--duration 3"}``; default ``--set``)."""
    from gyromj import arguments

    if not isinstance(name_or_path, (str, os.PathLike)):
        raise ArgumentTypeError(
            f"name_or_path must be a bundled scenario's name or a .toml file's path, got {type(name_or_path).__name__}"
        )
    name_or_path = str(name_or_path)
    overrides = arguments.strings("overrides", overrides)
    if labels is not None and not isinstance(labels, dict):
        raise ArgumentTypeError(f"labels must be a dict such as {{'duration=3': '--duration 3'}}, got {labels!r}")
    path = resolve_path(name_or_path)
    raw = read_toml(path, "scenario file")
    raw.setdefault("name", path.stem)
    weights = raw.get("control", {}).get("weights") if isinstance(raw.get("control"), dict) else None
    if isinstance(weights, str) and weights not in ("initial", "optimized") and not Path(weights).is_absolute():
        beside = path.parent / weights  # a weights file named in a scenario file lies beside it
        if beside.is_file():
            raw["control"]["weights"] = str(beside)
    recording = raw.get("excitation", {}).get("recording") if isinstance(raw.get("excitation"), dict) else None
    if isinstance(recording, str) and recording and not Path(recording).is_absolute():
        beside = path.parent / recording  # so is a recorded excitation
        if beside.is_file():
            raw["excitation"]["recording"] = str(beside)
    given = {}
    for item in overrides:
        key, value = parse_override(item)
        _set_dotted(raw, key, value)
        given[key] = labels.get(item, f"--set {echo(item)}") if labels else f"--set {echo(item)}"
    try:
        return validate(raw, source=str(path))
    except ConfigError as exc:
        # name the option that gave the bad value, not the scenario file
        message = str(exc).removeprefix(f"{path}: ")
        named = [shown for key, shown in given.items() if _names(message, key)]
        # a rule across fields (sim.ctrl_dt a multiple of sim.timestep) broken by an override of either
        named = named or [shown for key, shown in given.items() if re.search(rf"\b{re.escape(key)}\b", message)]
        if named:
            raise ConfigError(f"{', '.join(named)}: {message}") from None
        raise


def checked(value: Any, name: str = "scenario") -> Scenario:
    """A Scenario, the argument every entry point takes first; anything else refused naming it."""
    from gyromj import arguments

    return arguments.instance(name, value, Scenario, " (gyromj.load_scenario(name) reads one)")


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's tables, or ConfigError naming the file and what is wrong with it (``what`` names the
    file's role: "scenario file", "control.weights file")."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(path)!r} nests its arrays or tables too deeply to be read") from None
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read ({exc.strerror})") from None


def _names(message: str, key: str) -> bool:
    """Whether an error message is about the dotted key (or a part of it, or an item of a list)."""
    if message.startswith("unknown key "):
        bad = message.split("'")[1] if "'" in message else ""
        return bad == key or bad.startswith(key + ".") or key.startswith(bad + ".")
    subject = message.split(" must ")[0]  # the fields a rule names come before its "must"
    for word in re.findall(r"[A-Za-z_][\w.]*", subject):
        word = re.sub(r"\.\d+$", "", word)  # platform.inertia.0: an item of platform.inertia
        if word == key or word.startswith(key + ".") or key.startswith(word + "."):
            return True
    return False


def validate(raw: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a raw dict into a Scenario, turning pydantic's errors into one ConfigError line."""
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_describe(exc)}") from None
    except RecursionError:
        raise ConfigError(f"{source}: a value nests its arrays or tables too deeply to be read") from None


def parse_override(item: str) -> tuple[str, Any]:
    """Parse ``key=value``; the value is a TOML literal (``5``, ``1e-4``, ``true``, ``[0, 0.1, 0]``)
    or, failing that, a bare string (``road.profile=bump``)."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.isidentifier() for part in key.split(".")):
        raise ConfigError(f"--set must be key=value with a dotted key such as pedestal.mass=400, got {echo(item)!r}")
    text = text.strip()
    if not text:
        raise ConfigError(f"--set {echo(key)}: the value is empty")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except RecursionError:
        raise ConfigError(f"--set {echo(key)}: the value nests its arrays too deeply to be read") from None
    return key, value


def _set_dotted(raw: dict[str, Any], key: str, value: Any) -> None:
    node = raw
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {echo(key)}: {part!r} is a value, not a section")
        node = child
    node[parts[-1]] = value


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def field_info(dotted: str):
    """The pydantic field of a dotted key of the parameter set (aliases such as road.class too)."""
    model: type[BaseModel] = Scenario
    *sections, name = dotted.split(".")
    for part in sections:
        model = model.model_fields[part].annotation
    for key, info in model.model_fields.items():
        if name in (key, info.alias):
            return info
    raise KeyError(dotted)


def _field_info(loc: tuple[Any, ...]) -> tuple[type[BaseModel] | None, Any]:
    """The model that owns the last element of loc, and that field's info (None if unknown)."""
    model: type[BaseModel] = Scenario
    for part in loc[:-1]:
        field = model.model_fields.get(str(part))
        annotation = field.annotation if field else None
        if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
            return None, None
        model = annotation
    return model, model.model_fields.get(str(loc[-1])) if loc else None


def _describe(exc: ValidationError) -> str:
    """First error as 'field: rule, got value [unit]' (one line)."""
    err = exc.errors()[0]
    loc = tuple(p for p in err["loc"] if not isinstance(p, int))
    dotted = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in err["loc"]).lstrip(".")
    if err["type"] == "extra_forbidden":
        owner, _ = _field_info(loc)
        known = ", ".join(f.alias or k for k, f in owner.model_fields.items()) if owner else ""
        return f"unknown key {dotted!r} (known keys here: {known})"
    if err["type"] == "value_error" and not dotted:
        return str(err["msg"]).removeprefix("Value error, ")
    _, info = _field_info(loc)
    unit = ""
    if info is not None and isinstance(info.json_schema_extra, dict):
        u = info.json_schema_extra.get("unit", "")
        unit = f" [{u}]" if u and u != "-" else ""
    value = err.get("input")
    shown = "nothing" if err["type"] == "missing" else repr(value)
    if isinstance(value, float) and not math.isfinite(value):
        shown = str(value)
    rule = str(err["msg"]).replace("Input should be", "must be").replace("List should", "must")
    context = err.get("ctx") or {}
    if err["type"] == "list_type":  # a scalar where the field holds a list
        rule = "must be a list ([a, b, ...])"
    elif err["type"] == "too_short":
        rule = f"must have at least {context.get('min_length')} items"
    elif err["type"] == "too_long":
        rule = f"must have at most {context.get('max_length')} items"
    if err["type"] == "string_pattern_mismatch" and info is not None:
        rule = f"must be a {info.description}"
    why = f" ({info.description})" if err["type"] == "literal_error" and info is not None else ""
    return f"{dotted} {rule}{unit}, got {shown}{why}"
