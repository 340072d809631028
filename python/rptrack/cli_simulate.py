"""``rptrack simulate``: a simulated recording to try rptrack on, or to plan a sensor placement with."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from rptrack.cli_common import fail


def simulate(
    scenario: Annotated[str | None, typer.Argument(help="Scenario name (see --list).", show_default=False,
                                                   metavar="SCENARIO")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", metavar="DIR", help="Folder to write "
                                      "into.")] = Path("rptrack-sim"),
    format: Annotated[str, typer.Option("--format", metavar="FORMAT", help="mcap or sqlite3 (ROS 2), or ros1 "
                                        "(.bag).")] = "mcap",
    duration: Annotated[float | None, typer.Option(metavar="S", show_default=False, help="Seconds to simulate "
                                                   "[default: the scenario's].")] = None,
    seed: Annotated[int, typer.Option(metavar="N", help="Random seed (noise, random paths).")] = 0,
    realdata: Annotated[Path | None, typer.Option(help="Folder with the motion-capture flights (tiers_mocap_gt/"
                                                  "*.csv) that the avia_*_flight scenarios replay; default "
                                                  "$RPTRACK_REALDATA, else shared/realdata beside the checkout "
                                                  "or the working directory.", metavar="DIR")] = None,
    list_: Annotated[bool, typer.Option("--list", help="List the scenarios and exit.")] = False,
):
    """Write a simulated recording (PointCloud2 per sensor, /tf_static, ground truth as TUM)."""
    import json

    import numpy as np  # here, not at import: `rptrack --help` starts without NumPy

    from rptrack.sim.bag import FORMATS, ground_truth_names, write_bag
    from rptrack.sim.scenarios import MOCAP_ABSENT, SCENARIOS, describe, make_scenario

    if list_ or scenario is None:
        for name in SCENARIOS:
            typer.echo(f"{name:<28}{describe(name)}")
        if scenario is None and not list_:
            fail("give a scenario name (listed above)")
        return
    if scenario not in SCENARIOS:
        fail(f"unknown scenario {scenario!r}; `rptrack simulate --list` shows them")
    if format not in FORMATS:
        fail(f"--format must be one of {', '.join(FORMATS)}, got {format!r}")
    if duration is not None and not duration > 0:
        fail(f"--duration must be positive, got {duration}")
    flights = scenario.endswith("_flight") and scenario != "avia_random_flight"
    if realdata is not None:
        if not flights:
            fail(f"--realdata is for the scenarios that replay a motion-capture flight, not {scenario}")
        if not realdata.is_dir():
            fail(f"--realdata {realdata}: no such folder")
    sc = make_scenario(scenario, duration=duration, seed=seed, **({"root": realdata} if realdata else {}))
    if MOCAP_ABSENT in sc.description:
        typer.echo(f"rptrack: warning: {sc.description.split('[', 1)[1].rstrip(']')}; give --realdata DIR",
                   err=True)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / ("recording.bag" if format == "ros1" else "recording")
    if bag.exists():
        fail(f"{bag} exists already; choose another --out")
    t0 = time.perf_counter()
    info = write_bag(sc, bag, format)
    # Beside the bag: ground_truth.tum for one robot, ground_truth_<name>.tum per robot for several.
    gts = [out / f"{stem}.tum" for stem in ground_truth_names(sc)]
    for src, gt in zip(info["ground_truths"].values(), gts, strict=True):
        src.replace(gt)
    models = sc.models
    robots = [{"name": m.name, "length": m.length, "width": m.width, "height": m.height, "ground_truth": str(gt)}
              for m, gt in zip(models, gts, strict=True)]
    integrate = getattr(sc, "integrate", None)
    def spec(m) -> str:  # D,H for a round robot (the model fit then places a cylinder), else L,W,H
        return f"{m.length:g},{m.height:g}" if m.shape == "cylinder" else f"{m.length:g},{m.width:g},{m.height:g}"

    if len(models) == 1:
        model_args = f"--model {spec(models[0])}"
    else:  # one named model per robot; track then writes OUT_<name>.tum for each
        model_args = " ".join(f"--model {m.name}={spec(m)}" for m in models)
    cmd = (f"rptrack track {bag} --all-topics {model_args}"
           + (f" --integrate {integrate:g}" if integrate else "") + f" --out {out / 'estimate.tum'}")
    desc = {
        "scenario": scenario, "description": sc.description, "seed": seed, "duration_s": sc.duration,
        "frames": int(sc.n_frames), "rate_hz": sc.rate_hz, "format": format, "recording": str(bag),
        "ground_truth": str(gts[0]), "robot": {k: v for k, v in robots[0].items() if k != "ground_truth"},
        "robots": robots, "integrate_s": integrate, "world_frame": info["world_frame"],
        "sensors": [{"topic": t, "frame_id": f, "kind": type(c).__name__,
                     "world_T_sensor": np.round(p, 9).tolist()}
                    for t, f, c, p in zip(info["topics"], info["frame_ids"], sc.cameras, info["true_poses"],
                                          strict=True)],
        "track_with": cmd,
    }
    (out / "scenario.json").write_text(json.dumps(desc, indent=2) + "\n", encoding="utf-8")
    typer.echo(f"{scenario}: {sc.description}")
    typer.echo(f"wrote {bag} ({sc.n_frames} frames, {len(sc.cameras)} sensor(s)) in {time.perf_counter() - t0:.1f} s,"
               f" {', '.join(map(str, gts))} and {out / 'scenario.json'}")
    typer.echo(f"track it with: {cmd}")
