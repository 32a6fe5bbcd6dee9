"""``gyromj reproduce --out DIR`` (also ``scripts/reproduce_paper.py``): every study of the paper, a report.

Each study is a ``gyromj`` command run as its own process, two at a time (the studies are independent;
the launcher-vibration and battlefield runs spread their companion runs over the cores themselves). Each
claim's run is repeated with the physics timestep halved; a figure that moves by more than 2 % is
flagged. ``DIR/report.md`` has the claims table at the top, then the figures (``gyromj plot`` of each
log, and the comparison's own); ``DIR/logs/`` has the MCAP logs and ``DIR/summaries/`` the summaries.
The report records the commit and a hash of the resolved parameter sets of every study.
``--quick`` runs every study at a fraction of its length (for tests: the figures then mean little).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from gyromj.parameters import Sim
from gyromj.scenario import load
from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

HALVED = f"sim.timestep={Sim().timestep / 2!r}"  # the default physics timestep halved
MOVES_FLAG = 0.02


@dataclass
class Study:
    key: str
    scenario: str
    args: list[str] = field(default_factory=list)
    kind: str = "run"  # run, compare, or calibrate (the spectral model: no physics step to halve)
    halve: bool = True

    def command(self, out: Path, quick: bool, halved: bool) -> list[str]:
        tag = self.key + ("-halved" if halved else "")
        extra = ["--set", HALVED] if halved else []
        if self.kind == "calibrate":
            figure = out / "figures" / self.key / "launcher_spectra.png"
            base = ["calibrate", self.scenario, "--figure", str(figure), "--force"]
        elif self.kind == "compare":
            amplitudes = "0.001,0.05" if quick else "0.001,0.01,0.05,0.1"
            base = ["compare", self.scenario, "--amplitudes", amplitudes, "--out", str(out / "compare" / tag)]
            base += ["--duration", "0.5"] if quick else []
        else:
            base = ["run", self.scenario, *self.args, "--out", str(out / "logs" / f"{tag}.mcap"), "--force"]
            base += quick_args(self.scenario) if quick else []
        return ["gyromj", *base, *extra, "--summary-json", str(out / "summaries" / f"{tag}.json")]


def quick_args(scenario: str) -> list[str]:
    short = {"launcher-vibration": ["--set", "missiles.first_launch=1.0", "--set", "missiles.launch_interval=0.3",
                                    "--duration", "2.5", "--set", "study.seeds=2"],  # fmt: skip
             "battlefield": ["--duration", "6", "--set", "missiles.first_launch=2.0"],
             "battlefield-estimator": ["--duration", "6", "--set", "missiles.first_launch=2.0"]}  # fmt: skip
    return short.get(scenario, ["--duration", "1.0"])


STUDIES = [
    Study("launcher-vibration", "launcher-vibration"),
    Study("release-initial", "release", ["--set", "control.weights=initial"]),
    Study("release-optimized", "release", ["--set", "control.weights=optimized"]),
    Study("pedestal-feedforward", "pedestal-excitation", ["--set", "control.mode=feedforward"]),
    Study("pedestal-both", "pedestal-excitation", ["--set", "control.mode=both"]),
    Study("conical-scan", "conical-scan"),
    Study("battlefield", "battlefield"),
    Study("battlefield-estimator", "battlefield-estimator"),
    Study("compare", "release", kind="compare", halve=False),
    Study("launcher-spectra", "launcher-vibration", kind="calibrate", halve=False),
]


@dataclass
class Claim:
    claim: str
    paper: str
    ours: Callable[[dict], float]
    unit: str
    verdict: Callable[[float], str]
    studies: list[str]


def _sigma(key: str) -> Callable[[dict], float]:
    return lambda r: r["launcher-vibration"][f"sigma_accel_{key}_rad_s2"]


def _ratio(paper: float) -> Callable[[float], str]:
    return lambda v: (
        f"ratio {v / paper:.3f}" + (" (within ±15 %)" if abs(v / paper - 1) <= 0.15 else " (outside ±15 %)")
    )


def _db(r: dict) -> float:
    import math

    return 20 * math.log10(
        r["pedestal-feedforward"]["platform_rms_error_rad"] / r["pedestal-both"]["platform_rms_error_rad"]
    )


CLAIMS = [
    *[
        Claim(
            f"Figs. 6–7: std of the {k.replace('_', ' ')} angular acceleration",
            f"{v} rad/s²",
            _sigma(k),
            "rad/s²",
            _ratio(v),
            ["launcher-vibration"],
        )  # fmt: skip
        for k, v in PAPER.items()
    ],
    *[
        Claim(
            f"Figs. 6–7, spectral model: std of the {k.replace('_', ' ')} angular acceleration",
            f"{v} rad/s²",
            lambda r, k=k: r["launcher-spectra"][f"spectral_sigma_accel_{k}_rad_s2"],
            "rad/s²",
            _ratio(v),
            ["launcher-spectra"],
        )  # fmt: skip
        for k, v in PAPER.items()
    ],
    Claim(
        "Figs. 13–14: the optimized weights settle the released platform faster than the initial ones",
        "statement",
        lambda r: r["release-optimized"]["settling_time_s"],
        "s (optimized)",
        lambda v: "yes" if v is not None and v < 5.0 else "no (not settled within the run)",
        ["release-optimized"],
    ),  # fmt: skip
    Claim(
        "Figs. 13–14: with the initial weights the platform does not settle within the run",
        "statement",
        lambda r: r["release-initial"]["settling_time_s"],
        "s to settle to 2 % (initial)",
        lambda v: "yes" if v is None else f"no (settled at {v:.3f} s)",
        ["release-initial"],
    ),  # fmt: skip
    Claim(
        "Figs. 17–18: corrective control reduces the platform's deviation under pedestal excitation",
        "statement",
        _db,
        "dB (feedforward only → with correction)",
        lambda v: "yes" if v > 0 else "no",
        ["pedestal-feedforward", "pedestal-both"],
    ),  # fmt: skip
    Claim(
        "Figs. 19–20: the platform follows the conical scan",
        "statement",
        lambda r: 100 * r["conical-scan"]["tracking_error_rel"],
        "% of the cone (largest error after 0.5 s)",
        lambda v: "yes" if v < 2.0 else "no",
        ["conical-scan"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: platform rms error on the move (class E road, salvo)",
        "—",
        lambda r: r["battlefield"]["platform_rms_error_rad"] * 1e3,
        "mrad",
        lambda v: "≤ 1 mrad" if v <= 1 else "> 1 mrad",
        ["battlefield"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: isolation at 5 Hz, closed loop",
        "—",
        lambda r: r["battlefield"]["isolation_db"]["5"],
        "dB",
        lambda v: "≤ −20 dB" if v <= -20 else "> −20 dB",
        ["battlefield"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: the same from realisable sensors through the Kalman filter (tactical platform gyros, "
        "navigation-grade base IMU, 1 ms late)",
        "—",
        lambda r: r["battlefield-estimator"]["platform_rms_error_rad"] * 1e3,
        "mrad",
        lambda v: "≤ 0.5 mrad" if v <= 0.5 else "> 0.5 mrad",
        ["battlefield-estimator"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: isolation from realisable sensors, worst of 1–10 Hz",
        "—",
        lambda r: max(r["battlefield-estimator"]["isolation_db"][f] for f in ("1", "2", "5", "10")),
        "dB",
        lambda v: "≤ −20 dB" if v <= -20 else "> −20 dB",
        ["battlefield-estimator"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: the engine's linear model is trusted (10 % rms) up to",
        "—",
        lambda r: r["compare"]["linear_validity_amplitude_rad"] or 0.0,
        "rad",
        lambda v: "",
        ["compare"],
    ),  # fmt: skip
    Claim(
        "Beyond the paper: the paper's A, B (4.1–4.2) against the engine's, paper's configuration",
        "—",
        lambda r: r["compare"]["paper_model_ab_max_entry_rel_diff"],
        "largest relative difference",
        lambda v: "≤ 1e-3" if v <= 1e-3 else "> 1e-3",
        ["compare"],
    ),  # fmt: skip
]


def parameter_hash() -> str:
    """sha256 of the resolved parameter sets of every study's scenario (with its command's overrides), but
    for their one-line descriptions."""
    sets = {}
    for st in STUDIES:
        flat = load(st.scenario, st.args[1::2]).flat()  # args are --set pairs
        flat.pop("description")  # prose, not a parameter: rewording it does not stale the report
        for key in ("control.weights", "excitation.recording"):  # files: their contents, not where they lie
            if flat[key] and Path(flat[key]).is_file():
                flat[key] = hashlib.sha256(Path(flat[key]).read_bytes()).hexdigest()
        sets[st.key] = flat
    return hashlib.sha256(json.dumps(sets, sort_keys=True, default=str).encode()).hexdigest()[:16]


def commit() -> str:
    """The package's commit, marked when the checkout has uncommitted changes (gyromj.outputs.git_commit, as
    the logs record it)."""
    from gyromj.outputs import git_commit

    return git_commit()


LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"  # beside pyproject.toml, in a checkout


def environment() -> str:
    """This environment against requirements.lock (the tested versions, with hashes): the lock's sha256
    and whether every package it names is installed at its version, or which differ."""
    import re
    from importlib import metadata

    if not LOCK.is_file():
        return "no requirements.lock beside the package (an installed wheel): the environment is not checked"
    text = LOCK.read_text(encoding="utf-8")
    differ = []
    for name, version in re.findall(r"^([A-Za-z0-9_.-]+)==([^\s\\;]+)", text, flags=re.MULTILINE):
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            have = "missing"
        if have != version:
            differ.append(f"{name} {have} (locked {version})")
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    state = "every locked version installed" if not differ else "differs: " + ", ".join(differ[:8])
    return f"requirements.lock `{digest}`: {state}"


def _run(cmd: list[str], log: Path) -> tuple[int, float]:
    from gyromj.supervise import bound_to_parent

    start = time.perf_counter()
    gyromj = [sys.executable, "-m", "gyromj", *cmd[1:]]
    with log.open("w") as f:
        # cwd: the output folder, so that `-m` imports the installed package (not a source tree in the cwd)
        # bound_to_parent: a SIGKILL of reproduce takes the command it runs with it
        rc = subprocess.run(gyromj, stdout=f, stderr=subprocess.STDOUT, cwd=log.parent,
                            preexec_fn=bound_to_parent()).returncode  # fmt: skip
    return rc, time.perf_counter() - start


def reproduce(out: Path, quick: bool = False, workers: int = 2, progress=print) -> Path:
    out = out.resolve()
    for sub in ("logs", "summaries", "figures", "compare", "console"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for st in STUDIES:
        if st.kind == "calibrate":
            (out / "figures" / st.key).mkdir(exist_ok=True)
    jobs = [(st, False) for st in STUDIES] + [(st, True) for st in STUDIES if st.halve]
    # the longest first, so that the two slots finish together
    jobs.sort(key=lambda j: (j[0].key not in ("battlefield", "battlefield-estimator", "launcher-vibration"), j[1]))
    start = time.perf_counter()
    done = 0
    failures = []

    def one(job):
        st, halved = job
        cmd = st.command(out, quick, halved)
        tag = st.key + ("-halved" if halved else "")
        rc, wall = _run(cmd, out / "console" / f"{tag}.txt")
        return st, halved, cmd, rc, wall

    results: dict[str, dict] = {}
    halved_results: dict[str, dict] = {}
    commands: dict[str, str] = {}
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for st, halved, cmd, rc, wall in pool.map(one, jobs):
            done += 1
            tag = st.key + ("-halved" if halved else "")
            status = "ok" if rc == 0 else f"FAILED (exit {rc}, see console/{tag}.txt)"
            progress(
                f"[{done}/{len(jobs)}] {tag}: {status} in {wall:.0f} s ({time.perf_counter() - start:.0f} s so far)"
            )
            if rc != 0:
                failures.append(tag)
                continue
            summary = json.loads((out / "summaries" / f"{tag}.json").read_text())
            (halved_results if halved else results)[st.key] = summary
            if not halved:  # shown with DIR for the output folder
                commands[st.key] = " ".join(shlex.quote(c) for c in cmd).replace(str(out), "DIR")
    figures = draw_figures(out, results)
    report = write_report(out, results, halved_results, commands, figures, failures, time.perf_counter() - start, quick)
    return report


def draw_figures(out: Path, results: dict) -> dict[str, list[Path]]:
    from gyromj.plots import plot_log

    figures: dict[str, list[Path]] = {}
    for st in STUDIES:
        if st.key not in results:
            continue
        if st.kind == "compare":
            figures[st.key] = [Path(p) for p in results[st.key]["figures"]]
        elif st.kind == "calibrate":
            figures[st.key] = [out / "figures" / st.key / "launcher_spectra.png"]
        else:
            figures[st.key] = plot_log(out / "logs" / f"{st.key}.mcap", out / "figures" / st.key)
    return figures


def write_report(out, results, halved, commands, figures, failures, wall, quick) -> Path:
    lines = [
        "# Koruba, Dziopa & Krzysztofik (2010), reproduced with gyromj",
        "",
        f"Commit `{commit()}`; parameter hash `{parameter_hash()}` (sha256 of every study's resolved "
        f"parameter set); {environment()}; {wall / 60:.1f} min on this machine"
        f"{' — QUICK RUN: shortened studies' if quick else ''}. "
        "Made by `gyromj reproduce --out DIR`; each command below is what ran (DIR: this folder). The last column is "
        "how much the figure moves when the same command runs with the physics timestep halved "
        f"(`--set {HALVED}`); a move beyond 2 % is flagged.",
        "",
        "| claim of the paper | paper | ours | verdict | command | change at h/2 |",
        "|---|---|---|---|---|---|",
    ]
    for c in CLAIMS:
        if not all(s in results for s in c.studies):
            lines.append(f"| {c.claim} | {c.paper} | run failed | | | |")
            continue
        value = c.ours(results)
        moved = ""
        if all(s in halved for s in c.studies) and value is not None and c.ours(halved) is not None:
            other = c.ours(halved)
            change = (other - value) / value if value else 0.0
            moved = f"{100 * change:+.3f} %" + (" **⚑ > 2 %**" if abs(change) > MOVES_FLAG else "")
        elif c.studies in (["compare"], ["launcher-spectra"]):
            moved = "(linear models: no physics step)"
        cmd = " ; ".join(f"`{commands[s]}`" for s in c.studies)
        shown = "none (not settled)" if value is None else f"{value:.4g} {c.unit}"
        lines.append(f"| {c.claim} | {c.paper} | {shown} | {c.verdict(value)} | {cmd} | {moved} |")
    if failures:
        lines += ["", "Failed: " + ", ".join(failures) + " (see console/)."]
    lines += ["", "## Figures", ""]
    for key, paths in figures.items():
        lines.append(f"### {key}")
        lines.append("")
        for p in paths:
            lines.append(f"![{p.stem}]({Path(p).resolve().relative_to(out.resolve())})")
        lines.append("")
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``gyromj reproduce``'s options: the command line parses them, then calls :func:`run`."""
    from gyromj.outputs import FORCE_INTO_FOLDER

    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--quick", action="store_true", help="shortened studies (tests)")
    parser.add_argument("--workers", type=int, default=2, help="studies run at once (default 2)")
    parser.add_argument("--force", action="store_true", help=FORCE_INTO_FOLDER)


def run(args: argparse.Namespace) -> int:
    """``gyromj reproduce``: every study into args.out, the report written (0, or ValueError on bad input)."""
    from gyromj.outputs import check_folder, replacing_folder
    from gyromj.progress import note

    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = check_folder(Path(args.out), "--out", args.force).resolve()
    with replacing_folder(out, args.force, tell=note) as folder:
        report = reproduce(folder, quick=args.quick, workers=args.workers)
        for text in [report, *folder.glob("summaries/*.json"), *folder.glob("console/*.txt")]:  # paths as they will be
            text.write_text(text.read_text().replace(str(folder.resolve()), str(out)))
    print(f"report written to {out / report.name}")
    return 0
