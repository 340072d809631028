"""``rptrack eval``: one trajectory against its ground truth, or a whole results folder against a folder of
ground truth (see :mod:`rptrack.results`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from rptrack.cli_common import (
    Quiet,
    Verbose,
    check_plot_path,
    check_tolerance,
    fail,
    note,
    result,
    set_output,
)


def eval_cmd(
    estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM), or a results folder of `rptrack "
                                             "track` over several recordings.", metavar="ESTIMATE|RESULTS",
                                             show_default=False)],
    ground_truth: Annotated[Path | None, typer.Argument(
        help="Ground-truth trajectory (TUM); for a results folder, a folder of them matched by recording and "
             "robot name (default: the ground_truth*.tum beside each recording).", metavar="GROUND_TRUTH",
        show_default=False)] = None,
    tolerance: Annotated[float, typer.Option(help="Largest stamp difference for a match, in seconds.",
                                             metavar="S")] = 0.02,
    align: Annotated[bool, typer.Option("--align", "-a", help="Fit the estimate to the ground truth by a rigid "
                                        "transform first (as evo_ape -a). A results folder's table has both.")] = False,
    symmetry: Annotated[float, typer.Option(help="Heading errors modulo this many degrees: 360 compares full "
                                            "headings, 180 forgives a box's front/back, 90 a square's sides.",
                                            metavar="DEG")] = 360.0,
    plot: Annotated[Path | None, typer.Option(help="Write a plot here (.png, .pdf, .svg); a results folder gets "
                                              "one per recording and robot (RESULTS/REC/ROBOT_error.png) "
                                              "[default: no plot for one estimate].",
                                              metavar="FILE", show_default=False)] = None,
    quiet: Quiet = False,
    verbose: Verbose = 0,
):
    """Compare an estimated trajectory with ground truth: RMSE, mean, max, heading, tracked fraction.

    The tracked fraction is over the time the ground truth covers (an estimate stands for its own frame),
    so 100 Hz motion capture against a 5 Hz estimate is fair; poses are matched to ground-truth stamps
    within --tolerance for the errors, as evo_ape does. Given a results folder (`rptrack track DIR -o
    RESULTS`), every recording's robots are evaluated and the table goes to RESULTS/eval.md and eval.csv.
    """
    set_output(quiet, verbose)
    check_tolerance(tolerance, "between an estimate and a ground-truth stamp")
    if not (math.isfinite(symmetry) and 0 < symmetry <= 360):
        fail(f"--symmetry must be in (0, 360] degrees, got {symmetry}")
    if estimate.is_dir():
        return _eval_results(estimate, ground_truth, tolerance, symmetry, plot)
    if ground_truth is None:
        fail("give the ground-truth TUM file after the estimate (or a results folder instead of the estimate)")
    if plot is not None:
        check_plot_path(plot)
    for p in (estimate, ground_truth):
        if p.is_dir():
            fail(f"{p} is a folder: compare one estimate file with one ground-truth file, or give a results "
                 "folder first")
        if not p.is_file():
            fail(f"{p}: no such file")
    from rptrack.io.tum import read_comments
    from rptrack.results import evaluate_files

    try:
        acc, est, gt, observed = evaluate_files(estimate, ground_truth, tolerance, align, symmetry)
    except (ValueError, UnicodeDecodeError) as e:
        fail(str(e))
    if acc.n_matched == 0:
        span = f"{est[:, 0].min():.3f}-{est[:, 0].max():.3f} s vs {gt[:, 0].min():.3f}-{gt[:, 0].max():.3f} s"
        fail(f"no estimate within {tolerance:g} s of a ground-truth stamp ({span}): are both in the same time base?")
    result(acc.summary())
    if not acc.heading_n and observed is not None and not observed.any():
        note(f"heading: not observed in {estimate} (identity quaternions; see its header)")
    if plot is not None:
        from rptrack.plot import plot_trajectory

        comments = read_comments(estimate)
        robot = next((c.split("robot ", 1)[1].split(",")[0] for c in comments if "robot " in c), "")
        rmse = f"RMSE {100 * acc.rmse:.2f} cm, tracked {100 * acc.tracked_fraction:.0f}%"
        if acc.heading_n:
            rmse += f", heading RMSE {math.degrees(acc.heading_rmse):.1f} deg"
        plot_trajectory(est, gt, acc.stamps, acc.errors, plot, title=f"{estimate.name} vs {ground_truth.name}",
                        robot=robot, summary=rmse)
        note(f"wrote {plot}")


def _eval_results(results: Path, ground_truth: Path | None, tolerance: float, symmetry: float, plot: Path | None):
    from rptrack.results import EVAL_COLUMNS, SUMMARY_FILE, evaluate_results, markdown, read_results, write_tables

    if plot is not None:
        fail("--plot is for one estimate; a results folder gets a plot per recording and robot in its folders")
    if ground_truth is not None and not ground_truth.is_dir():
        fail(f"{ground_truth}: give a folder of ground-truth TUM files for a results folder"
             if ground_truth.is_file() else f"{ground_truth}: no such folder")
    if not read_results(results):
        fail(f"{results}: no recording results in it ({results}/*/{SUMMARY_FILE}); make them with "
             f"`rptrack track DATASET --out {results}`")

    def progress(row):
        if row.get("rmse_cm"):
            note(f"{row['recording']} {row['robot']}: RMSE {row['rmse_cm']} cm (aligned {row['rmse_aligned_cm']}),"
                 f" tracked {row['gt_tracked_pct']}% of the ground truth")
        else:
            note(f"{row['recording']} {row.get('robot', '')}: {row.get('note', '')}")

    rows = evaluate_results(results, ground_truth, tolerance, symmetry, on_row=progress)
    where = ground_truth or "beside the recordings"
    md, csv_path = write_tables(results, "eval", EVAL_COLUMNS, rows,
                                title=f"rptrack eval: {results} against the ground truth in {where} "
                                      f"(stamps within {tolerance:g} s)")
    result(markdown(EVAL_COLUMNS, rows).rstrip("\n"))
    note(f"wrote {md} and {csv_path}")
    if not any(r.get("rmse_cm") for r in rows):
        fail(f"no trajectory in {results} could be compared with a ground truth ({where}); see {md}", code=1)
