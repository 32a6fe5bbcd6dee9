"""The linear models: ``gyromj linearize``, ``compare`` and ``paper-model``."""

from __future__ import annotations

import argparse
from pathlib import Path

from gyromj.cli.common import load_scenario, output_file, output_folder, write_json
from gyromj.outputs import check_distinct  # standard library only: --help stays quick


def cmd_linearize(args: argparse.Namespace) -> int:
    import numpy as np

    from gyromj.controllers.feedback import load_weights
    from gyromj.controllers.linearize import controlled_subsystem
    from gyromj.controllers.lqr import describe_poles, design
    from gyromj.model import build

    s = load_scenario(args)
    out = output_file(args.out, "--out", args, (".npz", ".mat")) if args.out is not None else None
    bode = output_folder(args.bode, "--bode", args) if args.bode is not None else None
    check_distinct({"--out": out, "--bode": bode})
    scene = build(s)
    lin = controlled_subsystem(scene)
    if bode is not None and lin.meta["E"].shape[1] == 0:
        raise ValueError(f"--bode {bode}: scenario {s.name!r} has a fixed base: there is no base motion to reject")
    q, r, source = load_weights(scene)
    gains = design(lin.A, lin.B, q, r, s.sim.ctrl_dt, s.control.design)
    print(f"scenario {s.name}: {lin.A.shape[0]} states, {lin.B.shape[1]} inputs, {lin.meta['E'].shape[1]} disturbances")
    print("  states:  " + ", ".join(lin.state_names))
    print("  inputs:  " + ", ".join(lin.input_names))
    print("  disturbances: " + (", ".join(lin.meta["disturbance_names"]) or "none (fixed base)"))
    print("open-loop poles (continuous):")
    print("\n".join(describe_poles(np.linalg.eigvals(lin.A))))
    print(f"closed-loop poles, {gains.design} LQR, weights {source} (continuous, A - BK):")
    print("\n".join(describe_poles(gains.poles_continuous)))
    print(f"closed-loop poles sampled at {s.sim.ctrl_dt:g} s (spectral radius {gains.spectral_radius:.6f}):")
    print("\n".join(describe_poles(gains.poles_sampled, sampled=True, ctrl_dt=s.sim.ctrl_dt)))
    if out is not None:
        arrays = {
            "A": lin.A,
            "B": lin.B,
            "E": lin.meta["E"],
            "K": gains.K,
            "Q": gains.Q,
            "R": gains.R,
            "state_names": np.array(lin.state_names),
            "input_names": np.array(lin.input_names),
            "disturbance_names": np.array(lin.meta["disturbance_names"], dtype=str),
            "paper_names": np.array(lin.meta["paper_names"]),
            "operating_qpos": lin.qpos,
            "operating_qvel": lin.qvel,
            "operating_ctrl": lin.ctrl,
            "ctrl_dt": np.array(s.sim.ctrl_dt),
            "scenario": np.array(s.name),
        }
        from gyromj.outputs import replacing

        with replacing(out, args.force) as temporary, temporary.open("wb") as f:
            if out.suffix == ".npz":
                np.savez(f, **arrays)
            else:
                from scipy.io import savemat

                savemat(f, arrays)
        print(f"written to {out}")
    if bode is not None:
        from gyromj.outputs import replacing_folder
        from gyromj.plots import plot_disturbance_rejection
        from gyromj.progress import note

        with replacing_folder(bode, args.force, tell=note) as folder:
            written = plot_disturbance_rejection(lin, gains, folder)
        for path in written:
            print(bode / path.name)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from gyromj.compare import run_compare

    try:
        amplitudes = [float(a) for a in args.amplitudes.split(",")]
    except ValueError:
        raise ValueError(f"--amplitudes must be comma-separated numbers in rad, got {args.amplitudes!r}") from None
    out = output_folder(args.out, "--out", args)
    summary_path = output_file(args.summary_json, "--summary-json", args) if args.summary_json is not None else None
    check_distinct({"--out": out, "--summary-json": summary_path})
    s = load_scenario(args)
    # an initial displacement in rad (within the gimbals' stops), or a factor on the pedestal excitation
    high = 5.0 if s.excitation.kind == "pedestal" else 0.5
    if not amplitudes or any(not 0 < a <= high for a in amplitudes):
        what = "factors of the excitation" if high == 5.0 else "initial displacements in rad"
        raise ValueError(f"--amplitudes must be {what} in (0, {high:g}], got {args.amplitudes!r}")
    from gyromj.outputs import replacing_folder
    from gyromj.progress import note

    with replacing_folder(out, args.force, tell=note) as folder:
        summary = run_compare(s, amplitudes, folder)
    summary["figures"] = [str(out / Path(p).name) for p in summary["figures"]]
    unit = "x" if s.excitation.kind == "pedestal" else " rad"
    print(f"scenario {s.name}: total rms difference over the angles / their rms (linear - nonlinear)")
    for key, values in summary["rms_error_rel"].items():
        shown = (f"{a}{unit}: {100 * v:.3g} %" if v is not None else f"{a}{unit}: diverged" for a, v in values.items())
        print(f"  {key:<20} " + ", ".join(shown))
    print(
        f"  linear model trusted (within 10 % rms, closed loop) up to {summary['linear_validity_amplitude_rad']}{unit}"
    )
    print(f"  paper's A, B against the engine's: {summary['paper_model_ab_max_entry_rel_diff']:.3g} (paper's "
          f"configuration), {summary['paper_model_ab_max_entry_rel_diff_real_frames']:.3g} (real frames)")  # fmt: skip
    print(f"  figures and logs in {out}")
    if summary_path is not None:
        write_json(summary_path, summary, args)
        print(f"  summary written to {summary_path}")
    return 0


def cmd_paper_model(args: argparse.Namespace) -> int:
    from gyromj.compare_matrices import compare, paper_configuration

    out = output_file(args.summary_json, "--summary-json", args) if args.summary_json else None
    summary: dict = {}
    for key, real in (
        ("paper_model_ab_max_entry_rel_diff", False),
        ("paper_model_ab_max_entry_rel_diff_real_frames", True),
    ):
        result = compare(paper_configuration(args.scenario, args.set or [], real_frames=real))
        what = "real gyro frames" if real else "gyro frames negligible (the paper's configuration)"
        print(f"{what}: {result['entries_compared']} non-zero scaled entries of the paper's A and B, largest "
              f"relative difference from the engine's {result['max_entry_rel_diff']:.3g}; the engine's other "
              f"entries are at most {result['engine_only_max_rel_size']:.2g} of the largest")  # fmt: skip
        for name, value in list(result["differing_entries"].items())[:12]:
            print(f"    {name}: {value:.3g}")
        summary[key] = result["max_entry_rel_diff"]
        summary[key.replace("max_entry_rel_diff", "details")] = result
    if out is not None:
        write_json(out, summary, args)
        print(f"  summary written to {out}")
    return 0
