"""Results of many recordings: ground-truth matching, accuracy per robot, and tables over a dataset.

A dataset run (``rptrack track DIR --out RESULTS``, :mod:`rptrack.batch`) leaves one folder per recording,
``RESULTS/<recording>/`` with a TUM file per robot and a ``summary.json``, and a table over all of them,
``RESULTS/summary.md`` and ``.csv``. ``rptrack eval RESULTS [GROUND_TRUTH_DIR]`` reads those folders back,
finds each robot's ground truth (:func:`ground_truth_candidates`), and writes ``RESULTS/eval.md``/``.csv``
and an error plot per recording and robot. The tables are rewritten after every recording, so a long run
shows its progress in them and an interrupted one keeps what it finished.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rptrack.io.files import replacing

SUMMARY_FILE = "summary.json"
TUM_SUFFIX = ".tum"


# -- accuracy of one trajectory file against one ground-truth file


def evaluate_files(estimate: Path, ground_truth: Path, tolerance: float = 0.02, align: bool = False,
                   symmetry: float = 360.0):
    """``(accuracy, rows, truth, observed)`` of the TUM file ``estimate`` against ``ground_truth``, as
    ``rptrack eval`` computes it: rptrack marks a heading it did not observe with the identity quaternion and
    says so in the file's header, so those headings are left out (``observed``; None where not marked).
    Raises ValueError with a one-line message for a file without poses."""
    from rptrack.eval import evaluate, identity_rotations
    from rptrack.io.tum import read_comments, read_tum

    est, gt = read_tum(estimate), read_tum(ground_truth)
    for path, rows in ((estimate, est), (ground_truth, gt)):
        if len(rows) == 0:
            raise ValueError(f"{path}: the file has no poses (only comments or nothing)")
    marked = any(c.startswith("quaternion: the heading") for c in read_comments(estimate))
    observed = ~identity_rotations(est) if marked else None
    acc = evaluate(est, gt, tolerance=tolerance, align=align, heading_symmetry=symmetry, heading_mask=observed)
    return acc, est, gt, observed


def accuracy_record(estimate: Path, ground_truth: Path, tolerance: float = 0.02, symmetry: float = 360.0,
                    plot: Path | None = None, title: str = "", robot: str = "") -> dict:
    """The figures of the tables for one robot: raw and aligned (``evo_ape -a``) RMSE, mean and max (m),
    tracked fraction of the ground truth's time, heading RMSE (deg); an error plot to ``plot`` when given."""
    acc, est, gt, _ = evaluate_files(estimate, ground_truth, tolerance, symmetry=symmetry)
    aligned = evaluate_files(estimate, ground_truth, tolerance, align=True, symmetry=symmetry)[0]
    rec = {"ground_truth": str(ground_truth), "matched": acc.n_matched, "poses": acc.n_est,
           "tracked_fraction": _num(acc.tracked_fraction), "rmse": _num(acc.rmse), "mean": _num(acc.mean),
           "max": _num(acc.max), "rmse_aligned": _num(aligned.rmse) if aligned.n_matched >= 3 else None,
           "heading_rmse_deg": _num(math.degrees(acc.heading_rmse)) if acc.heading_n else None}
    if plot is not None and acc.n_matched:
        from rptrack.plot import plot_trajectory

        figures = f"RMSE {100 * acc.rmse:.2f} cm, tracked {100 * acc.tracked_fraction:.0f}%"
        plot_trajectory(est, gt, acc.stamps, acc.errors, plot, title=title or estimate.name, robot=robot,
                        summary=figures)
        rec["plot"] = str(plot)
    return rec


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


# -- where a recording's ground truth is


def ground_truth_candidates(robot: str, n_robots: int, recording: Path | None = None, relative: Path | None = None,
                            name: str | None = None, root: Path | None = None) -> list[Path]:
    """The files, in order, that may hold ``robot``'s ground truth for one recording.

    Without a ground-truth folder: beside the recording (``recording``: its file or folder; a folder's own
    files first), as ``rptrack simulate`` and :func:`rptrack.sim.bag.write_bag` write it:
    ``ground_truth_<robot>.tum``, ``<stem>_ground_truth_<robot>.tum`` and, for a run with one robot,
    ``ground_truth.tum``, ``<stem>_ground_truth.tum``. Only names that say "ground_truth": an earlier
    estimate beside the recording (``<robot>.tum``) must never be taken for its ground truth.

    Under a ground-truth folder ``root``, which holds nothing else: the same names and also ``<robot>.tum``,
    ``<stem>_<robot>.tum`` (and ``<stem>.tum`` for one robot) at the recording's place relative to the
    dataset (``relative``, e.g. ``seq1/recording.bag`` -> ``root/seq1/``), then in ``root/<name>/`` and as
    ``root/<name>_<robot>.tum`` / ``root/<name>.tum`` (``name``: the recording's results folder).
    A file named after the robot always comes before one for any robot.
    """
    def named(folder: Path, stem: str | None, loose: bool) -> list[Path]:
        mine = [f"ground_truth_{robot}"] + ([f"{stem}_ground_truth_{robot}"] if stem else [])
        anyone = ["ground_truth"] + ([f"{stem}_ground_truth"] if stem else [])
        if loose:
            mine += ([f"{stem}_{robot}"] if stem else []) + [robot]
            anyone += [stem] if stem else []
        return [folder / f"{n}.tum" for n in mine + (anyone if n_robots == 1 else [])]

    out: list[Path] = []
    if root is None and recording is not None:
        stem = recording.stem if recording.suffix and not recording.is_dir() else recording.name
        if recording.is_dir():
            out += named(recording, None, loose=False)
        out += named(recording.parent, stem, loose=False)
    if root is not None:
        if relative is not None:
            stem = relative.stem if relative.suffix else relative.name
            out += named(root / relative.parent, stem, loose=True)
            out += named(root / relative.with_suffix("") if relative.suffix else root / relative, None, loose=True)
        if name:
            out += named(root / name, None, loose=True)
            out += [root / f"{name}_{robot}.tum"] + ([root / f"{name}.tum"] if n_robots == 1 else [])
    return list(dict.fromkeys(out))


def find_ground_truth(robot: str, n_robots: int, **where) -> Path | None:
    """The first of :func:`ground_truth_candidates` that exists."""
    return next((p for p in ground_truth_candidates(robot, n_robots, **where) if p.is_file()), None)


# -- tables


SUMMARY_COLUMNS = [  # (header, key in a row)
    ("recording", "recording"), ("robot", "robot"), ("status", "status"), ("frames", "frames"),
    ("poses", "poses"), ("tracked % of frames", "tracked_pct"), ("first pose (s)", "first_pose_s"),
    ("frames/s", "fps"), ("RMSE (cm)", "rmse_cm"), ("RMSE aligned (cm)", "rmse_aligned_cm"), ("max (cm)", "max_cm"),
    ("tracked % of ground truth", "gt_tracked_pct"), ("why / error", "note"),
]
EVAL_COLUMNS = [
    ("recording", "recording"), ("robot", "robot"), ("poses", "poses"), ("matched", "matched"),
    ("tracked % of ground truth", "gt_tracked_pct"), ("RMSE (cm)", "rmse_cm"), ("RMSE aligned (cm)", "rmse_aligned_cm"),
    ("mean (cm)", "mean_cm"), ("max (cm)", "max_cm"), ("heading RMSE (deg)", "heading_rmse_deg"),
    ("ground truth", "ground_truth"), ("plot / note", "note"),
]


def _cm(x) -> str:
    return "" if x is None else f"{100 * x:.2f}"


def _pct(x) -> str:
    return "" if x is None else f"{100 * x:.1f}"


def accuracy_cells(acc: dict | None) -> dict:
    if not acc:
        return {}
    return {"rmse_cm": _cm(acc.get("rmse")), "rmse_aligned_cm": _cm(acc.get("rmse_aligned")),
            "mean_cm": _cm(acc.get("mean")), "max_cm": _cm(acc.get("max")),
            "gt_tracked_pct": _pct(acc.get("tracked_fraction")), "matched": str(acc.get("matched", "")),
            "heading_rmse_deg": "" if acc.get("heading_rmse_deg") is None else f"{acc['heading_rmse_deg']:.1f}"}


def summary_rows(records: Sequence[dict]) -> list[dict]:
    """One table row per recording and robot (one row for a recording that failed before its robots)."""
    rows = []
    for rec in records:
        base = {"recording": rec["recording"], "status": rec["status"], "frames": str(rec.get("merged_frames", "")),
                "fps": f"{rec['frames_per_s']:.1f}" if rec.get("frames_per_s") else ""}
        robots = rec.get("robots") or {}
        if rec["status"] != "ok" or not robots:
            rows.append({**base, "robot": ", ".join(robots), "note": rec.get("error", "")})
            if rec["status"] != "ok":
                continue
        for name, r in robots.items():
            first = r.get("first_pose_s")
            note = "; ".join(r.get("why", [])[:1])
            rows.append({**base, "robot": name, "poses": str(r["poses"]), "tracked_pct": _pct(r["tracked_fraction"]),
                         "first_pose_s": "" if first is None else f"{first:.1f}", "note": note,
                         **accuracy_cells(r.get("accuracy"))})
    return rows


def markdown(columns, rows) -> str:
    """A GitHub-flavoured markdown table (``|`` in cells escaped)."""
    def cell(v) -> str:
        return str(v if v is not None else "").replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(h for h, _ in columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(cell(r.get(k, "")) for _, k in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def csv_text(columns, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([h for h, _ in columns])
    w.writerows([[r.get(k, "") for _, k in columns] for r in rows])
    return buf.getvalue()


def write_text(path: Path, text: str):
    """``path`` replaced whole by ``text`` (UTF-8: recording names and error messages may hold any letter)."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_tables(folder: Path, stem: str, columns, rows, title: str = "") -> tuple[Path, Path]:
    """``folder/stem.md`` and ``folder/stem.csv``, each replaced whole (never half written)."""
    md, csv_path = folder / f"{stem}.md", folder / f"{stem}.csv"
    write_text(md, (f"# {title}\n\n" if title else "") + markdown(columns, rows))
    write_text(csv_path, csv_text(columns, rows))
    return md, csv_path


def write_summary(folder: Path, record: dict) -> Path:
    path = folder / SUMMARY_FILE
    write_text(path, json.dumps(record, indent=2, default=_json_default) + "\n")
    return path


def _json_default(o):
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_results(results: Path) -> list[dict]:
    """The ``summary.json`` of every recording folder in ``results``, in the order of the run's table
    (``summary.csv``) where there is one, else by name; each with ``folder`` set."""
    folders = sorted(p.parent for p in results.glob(f"*/{SUMMARY_FILE}"))
    order = []
    table = results / "summary.csv"
    if table.is_file():
        with open(table, newline="", encoding="utf-8") as fh:
            order = [row[0] for row in csv.reader(fh)][1:]
    rank = {name: i for i, name in reversed(list(enumerate(order)))}
    folders.sort(key=lambda f: (rank.get(f.name, len(rank)), f.name))
    out = []
    for f in folders:
        try:
            rec = json.loads((f / SUMMARY_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            rec = {"recording": f.name, "status": "error", "error": f"{f / SUMMARY_FILE}: unreadable ({err})"}
        rec["folder"] = f
        out.append(rec)
    return out


def evaluate_results(results: Path, ground_truth: Path | None = None, tolerance: float = 0.02,
                     symmetry: float = 360.0, plots: bool = True, on_row=None) -> list[dict]:
    """The eval table's rows for a results folder: each recording's robots against their ground truth,
    found under ``ground_truth`` (a folder) or, without it, beside the recordings; an error plot
    ``RESULTS/<recording>/<robot>_error.png`` each. ``on_row`` is called with each row as it is done."""
    rows = []
    for rec in read_results(results):
        folder: Path = rec["folder"]
        robots = rec.get("robots") or {}
        if not robots:
            rows.append({"recording": rec["recording"], "note": rec.get("error") or "no robot tracked"})
            continue
        source = Path(rec["input"]) if rec.get("input") else None
        relative = Path(rec["relative"]) if rec.get("relative") else None
        for robot, r in robots.items():
            row = {"recording": rec["recording"], "robot": robot, "poses": str(r.get("poses", ""))}
            est = folder / r["trajectory"] if r.get("trajectory") else None
            where = ({"root": ground_truth, "relative": relative, "name": rec["recording"]} if ground_truth
                     else {"recording": source})
            gt = find_ground_truth(robot, len(robots), **where)
            if est is None or not est.is_file():
                row["note"] = "no trajectory (no pose)"
            elif gt is None:
                row["note"] = "no ground truth found"
            else:
                try:
                    acc = accuracy_record(est, gt, tolerance, symmetry,
                                          plot=folder / f"{robot}_error.png" if plots else None,
                                          title=f"{rec['recording']}: {robot}", robot=robot)
                except ValueError as err:
                    row.update(ground_truth=str(gt), note=str(err))
                else:
                    row.update(accuracy_cells(acc), ground_truth=str(gt), poses=str(acc["poses"]))
                    if not acc["matched"]:
                        row["note"] = f"no pose within {tolerance:g} s of a ground-truth stamp"
                    elif acc.get("plot"):
                        row["note"] = str(Path(acc["plot"]).relative_to(results))
            rows.append(row)
            if on_row is not None:
                on_row(row)
    return rows
