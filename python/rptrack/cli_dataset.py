"""``rptrack track`` over a dataset: the command-line side of :mod:`rptrack.batch` (progress lines, the table,
the exit status)."""

from __future__ import annotations

from pathlib import Path

import typer

from rptrack.batch import make_jobs, run_jobs
from rptrack.cli_common import fail, note, result, warn
from rptrack.diagnostics import plural
from rptrack.inputs import Inputs
from rptrack.results import SUMMARY_COLUMNS, markdown, summary_rows, write_tables


def describe(rec: dict) -> str:
    """One line on a finished recording: its frames and, per robot, poses, tracked share and accuracy."""
    name = rec["recording"]
    if rec["status"] == "error":
        return f"{name}: failed: {rec.get('error', '')}"
    parts = []
    for robot, r in (rec.get("robots") or {}).items():
        text = f"{robot} {plural(r['poses'], 'pose')} ({100 * r['tracked_fraction']:.1f}% of frames)"
        acc = r.get("accuracy")
        if acc and acc.get("rmse") is not None:
            text += f", RMSE {100 * acc['rmse']:.2f} cm"
        parts.append(text)
    state = " (interrupted)" if rec["status"] == "interrupted" else ""
    fps = f", {rec['frames_per_s']:.1f} frames/s" if rec.get("frames_per_s") else ""
    return f"{name}{state}: {plural(rec.get('merged_frames', 0), 'frame')}{fps}; {'; '.join(parts)}"


def _missing_record(text: str, why: str) -> dict:
    return {"recording": text, "status": "error", "error": f"{text}: {why}", "robots": {}}


def run_dataset(found: Inputs, out: Path, models, config, options: dict, jobs: int,
                ground_truth: Path | None) -> None:
    """Tracks every recording of ``found`` into ``out/<recording>/`` and writes ``out/summary.md``/``.csv``
    after each; exits 1 when a recording failed (the others are done all the same), 130 on Ctrl-C."""
    if out.exists() and not out.is_dir():
        fail(f"--out {out} is a file; a dataset run writes a folder with one results folder per recording")
    if ground_truth is not None and not ground_truth.is_dir():
        fail(f"--ground-truth {ground_truth}: no such folder")
    if not found.recordings:
        fail("; ".join(f"{text}: {why}" for text, why in found.missing) or "no recordings to track")
    out.mkdir(parents=True, exist_ok=True)
    job_list = make_jobs(found.recordings, out, models, config, options, ground_truth)
    workers = max(1, min(jobs, len(job_list)))
    for text, why in found.missing:
        warn(f"{text}: {why}")
    processes = "1 process" if workers == 1 else f"{workers} processes"
    note(f"tracking {plural(len(job_list), 'recording')} in {processes}: one results folder each under {out}/")
    records: list[dict | None] = [None] * len(job_list)
    missing = [_missing_record(t, w) for t, w in found.missing]

    def table(final: list[dict]):
        return write_tables(out, "summary", SUMMARY_COLUMNS, summary_rows(final),
                            title=f"rptrack: {plural(len(final), 'recording')} tracked into {out}")

    def on_done(i: int, rec: dict):
        records[i] = rec
        for w in rec.get("warnings", []):
            warn(f"{rec['recording']}: {w}")
        done = sum(r is not None for r in records)
        note(f"[{done}/{len(records)}] {describe(rec)} -> {job_list[i].out}/")
        table([r for r in records if r is not None] + missing)  # the table as it stands, after every recording

    try:
        run_jobs(job_list, workers, on_done)
    except KeyboardInterrupt:
        final = [r if r is not None else {"recording": j.name, "status": "not run", "error": "not run (Ctrl-C)"}
                 for r, j in zip(records, job_list, strict=True)]
        md, _ = table(final + missing)
        typer.echo(f"rptrack: interrupted; the recordings finished so far are in {out}/ (see {md})", err=True)
        raise typer.Exit(130) from None
    final = [r for r in records if r is not None] + missing
    md, csv_path = table(final)
    result(markdown(SUMMARY_COLUMNS, summary_rows(final)).rstrip("\n"))
    note(f"wrote {md} and {csv_path}")
    failed = [r for r in final if r["status"] != "ok"]
    if failed:
        typer.echo(f"rptrack: error: {len(failed)} of {plural(len(final), 'recording')} failed "
                   f"({', '.join(r['recording'] for r in failed[:5])}{', ...' if len(failed) > 5 else ''}); "
                   f"see {md}", err=True)
        raise typer.Exit(1)
