"""The ``rptrack`` command line."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rptrack import __version__

app = typer.Typer(
    help="Marker-free ground-truth trajectories of robots and drones from LiDAR / ToF point clouds.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def fail(message: str, code: int = 2):
    """A user mistake: one line on stderr and a non-zero exit, no traceback."""
    typer.echo(f"rptrack: error: {message}", err=True)
    raise typer.Exit(code)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the trajectory, ground truth and plot.")] = Path("rptrack-demo"),
    profile: Annotated[str, typer.Option(help="Configuration profile: paper or default.")] = "default",
    duration: Annotated[float, typer.Option(help="Seconds of simulated recording.")] = 24.0,
    seed: Annotated[int, typer.Option(help="Random seed of the simulation.")] = 0,
):
    """Simulate a Turtlebot in a ToF-camera lab, track it and compare with the ground truth."""
    from rptrack import RobotModel, Tracker, TrackerConfig
    from rptrack.eval import evaluate
    from rptrack.io.tum import TumWriter, write_tum
    from rptrack.plot import plot_trajectory
    from rptrack.sim import iter_frames, turtlebot_scenario

    if profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    scenario = turtlebot_scenario("square", duration=duration, resolution=(352, 287), seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    model = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    tracker = Tracker([model], TrackerConfig(profile=profile))
    typer.echo(f"rptrack {__version__} demo: a Turtlebot driving a square, seen by a 352x287 ToF camera at 5 Hz "
               f"for {duration:g} s (profile {profile})")
    est, times, n_points = [], [], []
    t_start = time.perf_counter()
    with TumWriter(out / "estimate.tum") as writer:
        for points, stamp in iter_frames(scenario):
            t0 = time.perf_counter()
            poses = tracker.process(points, stamp)
            times.append(time.perf_counter() - t0)
            n_points.append(len(points))
            for pose in poses:
                writer.write(pose)
                est.append([pose.stamp, *pose.position, pose.yaw])
    from rptrack.sim import ground_truth

    gt = ground_truth(scenario)
    write_tum(out / "ground_truth.tum", gt)
    est = np.array(est).reshape(-1, 5)
    acc = evaluate(est, gt, tolerance=1e-3)
    plot_trajectory(est, gt, acc.stamps, acc.errors, out / "trajectory.png", title="rptrack demo: Turtlebot, square")
    typer.echo(f"frames: {len(times)} ({np.mean(n_points):.0f} points each), tracking {1000 * np.median(times):.1f} ms "
               f"per frame (median), {time.perf_counter() - t_start:.1f} s in all with the simulation")
    typer.echo(f"accuracy: {acc.summary()}")
    if len(est):
        typer.echo(f"first pose {est[0, 0] - gt[0, 0]:.1f} s into the recording (the robot must move, then be "
                   "seen for 2 s)")
    typer.echo(f"wrote {out}/estimate.tum, {out}/ground_truth.tum, {out}/trajectory.png")


@app.command()
def models():
    """List the built-in robot models with their datasheet dimensions."""
    from rptrack.models import describe, library

    typer.echo(f"{'name':<20}{'length':>8}{'width':>8}{'height':>8}  description")
    for name, m in library().items():
        typer.echo(f"{name:<20}{m.length:>8.3f}{m.width:>8.3f}{m.height:>8.3f}  {describe(name)}")
    typer.echo("\nUse --model NAME, or --model L,W,H (metres) for any other robot.")


@app.command("eval")
def eval_cmd(
    estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).")],
    ground_truth: Annotated[Path, typer.Argument(help="Ground-truth trajectory (TUM).")],
    tolerance: Annotated[float, typer.Option(help="Largest stamp difference for a match (s).")] = 0.02,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG plot here.")] = None,
):
    """Compare an estimated trajectory with ground truth: RMSE, mean, max, tracked fraction."""
    from rptrack.eval import evaluate
    from rptrack.io.tum import read_tum

    for p in (estimate, ground_truth):
        if not p.is_file():
            fail(f"{p}: no such file")
    try:
        est, gt = read_tum(estimate), read_tum(ground_truth)
    except (ValueError, UnicodeDecodeError) as e:
        fail(str(e))
    if len(gt) == 0:
        fail(f"{ground_truth}: no poses in the file")
    acc = evaluate(est, gt, tolerance=tolerance)
    typer.echo(acc.summary())
    if plot is not None:
        from rptrack.plot import plot_trajectory

        plot_trajectory(est, gt, acc.stamps, acc.errors, plot)
        typer.echo(f"wrote {plot}")


@app.callback(invoke_without_command=True)
def _root(version: Annotated[bool, typer.Option("--version", help="Print the version and exit.")] = False):
    if version:
        typer.echo(__version__)
        raise typer.Exit()


def main():
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("rptrack: interrupted; poses written so far are on disk", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
