"""``gyromj sweep``: one scenario over the product of a parameter grid and seeds.

Every combination of the ``--grid key=v1,v2,...`` values and ``--seeds N`` seeds (seed, seed+1, ...)
is one run, identified by a hash of its overrides and seed. Each finished run leaves a record
(``DIR/runs/ID.json``: parameters, seed, status, error, wall time, the flattened summary) and the results
table ``DIR/results.csv`` (one row per run) is rewritten from the records as runs finish. A run that
fails is recorded with its error and the sweep goes on; re-running the same command skips the runs
whose record says ok (failed ones are tried again). With ``--logs`` each run writes ``DIR/logs/ID.mcap``.

Runs go through :mod:`gyromj.executor`: local worker processes by default, or an existing Dask cluster
with ``--cluster ADDRESS``. A sweep's run is a single run: the scenario's own companion runs
(``[study]`` seeds and control-off baseline) are switched off, the grid and seeds take their place.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gyromj.errors import ConfigError
from gyromj.progress import eta_text, on_terminal
from gyromj.scenario import Scenario, load

RESULTS = "results.csv"
MAX_RUNS = 10_000  # one sweep's runs: each is validated before any starts
MANIFEST = "sweep.json"  # the plan's run ids: a folder resumes only the sweep it holds
FIRST_COLUMNS = ["run_id", "status", "seed", "wall_time_s", "error"]


def split_values(text: str) -> list[str]:
    """Split ``v1,v2,...`` on the commas outside brackets (``[1, 2],[3, 4]`` is two values)."""
    values, depth, current = [], 0, ""
    for char in text:
        if char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    values.append(current.strip())
    return values


def parse_grid(items: list[str]) -> dict[str, list[str]]:
    """``["key=v1,v2", ...]`` -> {key: [v1, v2]}; ConfigError naming the item on bad syntax."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part.isidentifier() for part in key.split(".")):
            raise ConfigError(f"--grid must be key=v1,v2,... with a dotted key such as road.class=E,F, got {item!r}")
        values = split_values(text)
        if not text.strip() or any(not v for v in values):
            raise ConfigError(f"--grid {key}: every value must be non-empty, got {text!r}")
        if key in grid:
            raise ConfigError(f"--grid {key}: given twice")
        grid[key] = values
    return grid


@dataclass(frozen=True)
class SweepRun:
    run_id: str
    seed: int
    values: tuple[tuple[str, str], ...]  # (key, value text) in grid order
    scenario: Scenario

    @property
    def overrides(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.values]


def plan(scenario: str, grid: dict[str, list[str]], seeds: int, overrides: list[str]) -> list[SweepRun]:
    """Every run of the sweep, each validated (an unknown key or a bad value fails here, before any run)."""
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    for key, flag in (("seed", "--seeds"), ("duration", "--duration")):  # (each run's own, set by the plan)
        if key in grid:
            raise ConfigError(f"--grid {key}: a sweep sets each run's {key} itself; use {flag}")
    total = seeds * math.prod(len(values) for values in grid.values())
    if total > MAX_RUNS:
        raise ConfigError(f"--grid x --seeds must make at most {MAX_RUNS} runs, got {total}; split the sweep")
    base = load(scenario, overrides)
    runs = []
    for combination in itertools.product(*grid.values()):
        values = tuple(zip(grid, combination))
        for k in range(seeds):
            seed = base.seed + k
            cell = [f"{key}={value}" for key, value in values]
            try:
                s = load(scenario, [*overrides, *cell, f"seed={seed}"])
            except ConfigError as exc:
                raise ConfigError(f"--grid {', '.join(cell)}: {exc}") from None
            single = s.study.model_copy(update={"seeds": 1, "control_off_baseline": False})
            s = s.model_copy(update={"study": single, "sim": s.sim.model_copy(update={"progress": False})})
            key = json.dumps({"scenario": s.name, "overrides": overrides, "cell": cell, "seed": seed})
            runs.append(SweepRun(hashlib.sha1(key.encode()).hexdigest()[:12], seed, values, s))
    return runs


def flatten(summary: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Scalars of a summary under dotted keys (lists, like the isolation curve, are left out)."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        elif not isinstance(value, list):
            out[f"{prefix}{key}"] = value
    return out


def execute(raw: dict[str, Any], log_path: str | None) -> dict[str, Any]:
    """Run one sweep cell (in a worker) and return its status, wall time and flattened summary."""
    from gyromj.study import run_logged

    start = time.perf_counter()
    try:
        summary = run_logged(raw, log_path, json.dumps(raw), force=True).to_dict()
        return {"status": "ok", "error": "", "wall_time_s": time.perf_counter() - start, "summary": flatten(summary)}
    except Exception as exc:  # recorded, and the sweep goes on
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "wall_time_s": time.perf_counter() - start}


class Progress:
    """A progress bar on stderr (one line per finished run when stderr is not a terminal), with the time
    left as every long command gives it (gyromj.progress.eta_text)."""

    def __init__(self, total: int, skipped: int, enabled: bool = True):
        self.total, self.skipped, self.done, self.failed = total, skipped, 0, 0
        self.enabled, self.start = enabled, time.perf_counter()
        self.tty = on_terminal()

    def __call__(self, status: str | None = None) -> None:
        if status is not None:
            self.done += 1
            self.failed += status != "ok"
        if not self.enabled:
            return
        finished = self.done + self.skipped
        width = 30
        filled = int(width * finished / max(self.total, 1))
        elapsed = time.perf_counter() - self.start
        line = (
            f"[{'#' * filled}{'.' * (width - filled)}] {finished}/{self.total} runs "
            f"({self.failed} failed, {self.skipped} already done), {elapsed:.0f} s"
            + eta_text(elapsed, self.done, self.total - self.skipped)  # (the pace of this sweep's own runs)
        )
        if self.tty:
            print("\r" + line, end="\n" if finished == self.total else "", file=sys.stderr, flush=True)
        elif status is not None or finished == self.total:
            print(line, file=sys.stderr, flush=True)


# What a run's record holds (the worker's result joined to its cell), with the types it must have
RECORD_FIELDS = {"run_id": str, "status": str, "seed": int, "values": list, "wall_time_s": (int, float),
                 "error": str}  # fmt: skip


def _readable(path: Path) -> dict[str, Any] | None:
    """A run's record as this program wrote it, or None when it is not (damaged, edited, another's)."""
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(record, dict) or record.get("run_id") != path.stem:
        return None
    if any(not isinstance(record.get(k), kind) or isinstance(record.get(k), bool) and kind is not str
           for k, kind in RECORD_FIELDS.items()):  # fmt: skip
        return None
    if not isinstance(record.get("summary", {}), dict):
        return None
    pairs = record["values"]  # [[grid key, value], ...]
    if not all(isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) for pair in pairs):
        return None
    return record


def read_records(out: Path, ids: set[str] | None = None) -> tuple[dict[str, dict[str, Any]], list[Path]]:
    """The run records in DIR/runs by run id (of the runs ``ids`` names, when given: a file of another
    sweep copied there is not this sweep's), and the record files that cannot be read as one (those runs
    are not done: a resumed sweep runs them again and writes their records anew)."""
    records, unreadable = {}, []
    for path in sorted((out / "runs").glob("*.json")):
        if ids is not None and path.stem not in ids:
            continue
        record = _readable(path)
        if record is None:
            unreadable.append(path)
        else:
            records[record["run_id"]] = record
    return records, unreadable


def write_table(out: Path, grid_keys: list[str], ids: set[str] | None = None) -> Path:
    """Rewrite DIR/results.csv from the records (one row per run of ``ids``, when given)."""
    records, _ = read_records(out, ids)
    summary_keys = sorted({k for r in records.values() for k in r.get("summary", {})})
    columns = FIRST_COLUMNS + grid_keys + [k for k in summary_keys if k not in grid_keys]
    table = out / RESULTS
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    for r in records.values():
        row = {**r.get("summary", {}), **dict(r["values"])}
        row.update({k: r[k] for k in FIRST_COLUMNS})
        writer.writerow({k: row.get(k, "") for k in columns})
    from gyromj.outputs import write_text

    write_text(table, text.getvalue(), force=True)  # the sweep's own table, rewritten whole each time
    return table


def check_sweep_folder(out: Path, runs: list[SweepRun]) -> Path:
    """The sweep's folder, before any work: new (its parent writable), or the folder of this same sweep
    (resumed). A folder holding anything else is refused: a sweep never writes over other files."""
    from gyromj.outputs import LogPathError, check_folder

    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:  # (check_folder's rule, for a resumed one too)
        raise LogPathError(f"--out {out}: is the current folder or holds it; name a folder of its own")
    if not out.exists():
        return check_folder(out, "--out")
    if not out.is_dir():
        raise LogPathError(f"--out {out}: exists and is a file, not a folder")
    for name in (RESULTS, MANIFEST, "runs", "logs"):  # what the sweep writes there, each of its own kind
        where = out / name
        folder = name in ("runs", "logs")
        if where.exists() and not (where.is_dir() if folder else where.is_file()):
            kind = "a folder" if folder else "a regular file"
            raise LogPathError(f"--out {out}: {name} is not {kind} as the sweep writes it; move it away")
    manifest = out / MANIFEST
    ids = sorted(r.run_id for r in runs)
    if manifest.is_file():
        try:
            held = json.loads(manifest.read_text())["run_ids"]
        except (ValueError, KeyError, TypeError):
            held = None
        if held == ids:
            return out
        raise LogPathError(f"--out {out}: holds another sweep (other grid, seeds or overrides); choose a new folder")
    if any(out.iterdir()):
        raise LogPathError(f"--out {out}: the folder exists and is not a sweep's; choose a new folder")
    return out


def sweep(
    runs: list[SweepRun], grid_keys: list[str], out: Path, executor, logs: bool, show: bool = True, stop=None
) -> dict:
    """Run what is not done yet; returns counts {"ran", "skipped", "failed", "interrupted"}.

    stop(): polled while runs are pending; True cancels the rest (their records are not written)."""
    from gyromj.executor import LocalExecutor

    if isinstance(executor, LocalExecutor):
        from gyromj.study import load_kernels

        load_kernels()  # here, once, before the workers: they load them from the cache
    (out / "runs").mkdir(parents=True, exist_ok=True)
    manifest = out / MANIFEST
    if not manifest.exists():
        from gyromj.outputs import write_text

        write_text(manifest, json.dumps({"run_ids": sorted(r.run_id for r in runs)}) + "\n")
    if logs:
        (out / "logs").mkdir(exist_ok=True)
    ids = {r.run_id for r in runs}
    records, unreadable = read_records(out, ids)
    done = {rid for rid, r in records.items() if r["status"] == "ok"}
    if unreadable and show:  # edited or damaged: run again rather than trusted or failed on
        named = unreadable[0].name + (", ..." if len(unreadable) > 1 else "")
        print(f"  {len(unreadable)} run records in {out / 'runs'} cannot be read as this program wrote them "
              f"({named}): those runs run again", file=sys.stderr)  # fmt: skip
    todo = [r for r in runs if r.run_id not in done]
    unlogged = [rid for rid in done if logs and not (out / "logs" / f"{rid}.mcap").exists()]
    if unlogged and show:  # --logs asked of runs already done without it: say so rather than skip silently
        print(f"  {len(unlogged)} runs already done have no log (done without --logs); a sweep in a new folder "
              "logs them", file=sys.stderr)  # fmt: skip
    progress = Progress(len(runs), len(runs) - len(todo), show)
    progress()
    pending = {}
    try:
        for r in todo:
            log = str(out / "logs" / f"{r.run_id}.mcap") if logs else None
            pending[executor.submit(execute, r.scenario.model_dump(by_alias=True), log)] = r
        while pending:
            if stop is not None and stop():
                executor.close(cancel=True)
                write_table(out, grid_keys, ids)
                ran = len(todo) - len(pending)
                return {"ran": ran, "skipped": len(runs) - len(todo), "failed": progress.failed, "interrupted": True}
            finished = [f for f in pending if f.done()]
            if not finished:
                time.sleep(0.1)
                continue
            for future in finished:
                r = pending.pop(future)
                try:
                    result = future.result()
                except Exception as exc:  # the worker itself died
                    result = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "wall_time_s": 0.0}
                record = {"run_id": r.run_id, "seed": r.seed, "values": list(r.values), **result}
                from gyromj.outputs import write_text

                # (force: a record of an earlier try of this run, failed or unreadable, is the sweep's own)
                write_text(out / "runs" / f"{r.run_id}.json", json.dumps(record, indent=1, default=str), force=True)
                write_table(out, grid_keys, ids)
                progress(result["status"])
    except BaseException:
        executor.close(cancel=True)
        raise
    write_table(out, grid_keys, ids)
    return {"ran": len(todo), "skipped": len(runs) - len(todo), "failed": progress.failed, "interrupted": False}
