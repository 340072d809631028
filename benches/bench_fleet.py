"""Identical robots (issue 17): each robot of a fleet scenario against the same robot driving alone, and
against the tracker without its fleet handling, in one run (default profile).

For every fleet scenario (robots of one model) it tracks

* **fleet**: all robots, named by their true starting positions (what `rptrack track --start-at NAME=X,Y`
  gives a user), so that swaps count poses on the wrong robot whatever order the robots are found in;
* **no fleet handling**: the same, with the fleet code switched off (no prediction gate, no hold, no split:
  every robot is matched as a robot of a unique model would be), the baseline of the same run;
* **alone**: each robot in the same recording with the others removed (the issue's RMSE reference).

and prints, per robot: tracked fraction of its visible frames (offline / live, and offline alone), RMSE
offline, the RMSE alone and the ratio, swapped poses (nearer another robot's truth by 30 cm), identity switches and the
live poses measured on a part of a split cluster, then
the issue's targets (no swapped pose, >= 95% tracked, RMSE within 1.3x alone) for the fleet run.

    python benches/bench_fleet.py [--duration 30] [--scenarios NAME ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_accuracy import pose_metrics, replay  # noqa: E402  (the accuracy bench's metrics and frame loop)
from rptrack import Tracker, TrackerConfig  # noqa: E402
from rptrack.sensors.integration import ScanIntegrator  # noqa: E402
from rptrack.sim import ground_truth  # noqa: E402
from rptrack.sim.scenarios import make_scenario  # noqa: E402
from rptrack.tracking import fleet  # noqa: E402

FLEET_SET = ("tof_turtlebot_pass", "tof_three_turtlebots_pass", "tof_turtlebots_close_pass", "tof_turtlebots_cross",
             "tof_three_turtlebots_close", "avia_tello_pair")


def track(scenario, starts: dict | None) -> tuple[list[dict], float]:
    """Per robot of ``scenario``: tracked fractions, RMSE, swaps and switches (offline; tracked also live)."""
    models = scenario.models
    tracker = Tracker(models, TrackerConfig(), viewpoints=[c.position for c in scenario.cameras], starts=starts)
    window = getattr(scenario, "integrate", None)
    live, visible, stamps, seconds, _ = replay(scenario, tracker, ScanIntegrator(window) if window else None)
    half = 0.5 * float(np.median(np.diff(stamps)))
    pairs = [(a, a.robot.model) for a in scenario.actors]
    out = []
    for i, m in enumerate(models):
        flying = bool(getattr(scenario.actors[i].robot, "flying", False))
        st = {"robot": m.name}
        for kind, poses in (("offline", tracker.smoothed(m.name)), ("live", live[m.name])):
            at = np.array([p.stamp for p in poses])
            covered = (np.min(np.abs(stamps[:, None] - at[None, :]), axis=1) <= half + 1e-9 if len(at)
                       else np.zeros(len(stamps), bool))
            st[f"tracked_{kind}"] = float((covered & visible[:, i]).sum() / max(visible[:, i].sum(), 1))
            if kind == "offline":
                st.update(pose_metrics(scenario, pairs, i, poses, flying, m))
            else:
                st["split"] = sum(bool(p.extra.get("split")) for p in poses)  # live poses from a split cluster
        out.append(st)
    return out, seconds


def alone(scenario, i: int):
    """``scenario`` with only its robot ``i`` (same path, sensors, room, noise seed)."""
    actor = scenario.actors[i]
    return dataclasses.replace(scenario, robot=actor.robot, path=actor.path, others=())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="*", default=list(FLEET_SET))
    args = ap.parse_args()
    print("| scenario | robot | run | tracked offline / live | alone tracked | RMSE (cm) | alone RMSE (cm) | ratio "
          "| swaps / switches | live poses from a split |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    misses = []
    for name in args.scenarios:
        sc = make_scenario(name, duration=args.duration, seed=args.seed)
        starts = {m.name: tuple(ground_truth(sc, np.array([0.0]), robot=i)[0, 1:3]) for i, m in enumerate(sc.models)}
        solo = [track(alone(sc, i), None)[0][0] for i in range(len(sc.models))]
        with_fleet, s1 = track(sc, starts)
        names = fleet.fleet_names
        fleet.fleet_names = lambda models: set()  # the tracker without its fleet handling
        try:
            without, s0 = track(sc, starts)
        finally:
            fleet.fleet_names = names
        for run, rows in (("fleet", with_fleet), ("no fleet handling", without)):
            for st, own in zip(rows, solo, strict=True):
                r = own["rmse"]
                ratio = st["rmse"] / r if r > 0 else float("nan")
                print(f"| {name} | {st['robot']} | {run} | {100 * st['tracked_offline']:.1f}% / "
                      f"{100 * st['tracked_live']:.1f}% | {100 * own['tracked_offline']:.1f}% | {100 * st['rmse']:.2f} "
                      f"| {100 * r:.2f} | {ratio:.2f} "
                      f"| {st['swaps']} / {st['switches']} | {st['split']} |", flush=True)
                if run == "fleet":
                    for ok, what in ((st["swaps"] == 0, f"{st['swaps']} swapped poses"),
                                     (st["tracked_offline"] >= 0.95, f"tracked {100 * st['tracked_offline']:.1f}%"),
                                     (ratio <= 1.3, f"RMSE {ratio:.2f}x alone")):
                        if not ok:
                            misses.append(f"{name}, {st['robot']}: {what}")
        print(f"  ({name}: {s1:.1f} s with fleet handling, {s0:.1f} s without)", file=sys.stderr)
    print("\nTargets (fleet run, offline): no swapped pose, >= 95% of visible frames, RMSE <= 1.3x alone.")
    print("\n".join(f"- missed: {m}" for m in misses) if misses else "- all met")


if __name__ == "__main__":
    main()
