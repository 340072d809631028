"""The acceptance figures of benches/bench_accuracy.py, computed from one run's rows (issues 10, 11 and 13), and
the thresholds its metrics share with them."""

from __future__ import annotations

import numpy as np

RAW = "+raw"  # a single-ToF scenario with raw flying pixels (see the module docstring)
MOVED = 0.05  # m from where it stood in the first frame: the robot has started moving
UNSEEN = 0.5  # s: a robot out of view longer than this is reported again once seen, and not before


def verdict(results: dict) -> list[str]:
    """The acceptance figures, computed from this run's rows (offline unless said)."""
    def of(profile):
        return {(n, r): st for (n, r, p), st in results.items() if p == profile}

    paper, default = of("paper"), of("default")
    out = []
    common = [k for k in default if k in paper and np.isfinite(paper[k]["rmse_offline"])
              and np.isfinite(default[k]["rmse_offline"])]
    if common:
        pm, dm = (np.mean([prof[k]["rmse_offline"] for k in common]) for prof in (paper, default))
        out.append(f"- Mean RMSE over the {len(common)} rows both profiles track: paper {100 * pm:.2f} cm, default "
                   f"{100 * dm:.2f} cm ({100 * (1 - dm / pm):.0f}% lower).")
    lost = [k for k in default if k in paper and not np.isfinite(paper[k]["rmse_offline"])
            and np.isfinite(default[k]["rmse_offline"])]
    for name, robot in lost:
        out.append(f"- {name}, {robot}: the paper profile never tracks it; default RMSE "
                   f"{100 * default[(name, robot)]['rmse_offline']:.2f} cm.")
    for field, what in (("yaw_offline", "all poses"), ("yaw_driving_offline", "while driving")):
        yaws = [(st[field], key) for key, st in default.items() if not st["flying"] and np.isfinite(st[field])]
        if yaws:
            worst, key = max(yaws)
            within = sum(y <= 5.0 for y, _ in yaws)
            out.append(f"- Yaw RMS of ground robots, default, {what}: {within}/{len(yaws)} within 5 deg, at most "
                       f"{worst:.1f} deg ({key[0]}, {key[1]}), mean {np.mean([y for y, _ in yaws]):.1f} deg.")
    for kind in ("offline", "live"):
        tracked = [(st[f"tracked_{kind}"], key) for key, st in default.items()]
        if tracked:
            worst, key = min(tracked)
            within = sum(t >= 0.97 for t, _ in tracked)
            out.append(f"- Tracked fraction of visible frames, default, {kind}: {within}/{len(tracked)} robots at "
                       f"97% or more, lowest {100 * worst:.1f}% ({key[0]}, {key[1]}), mean "
                       f"{100 * np.mean([t for t, _ in tracked]):.1f}%.")
        delays = [(st[f"delay_{kind}"], key) for key, st in default.items() if np.isfinite(st[f"delay_{kind}"])]
        if delays:
            worst, key = max(delays)
            within = sum(d <= 0.3 for d, _ in delays)
            out.append(f"- First pose after first visibility, default, {kind}: {within}/{len(delays)} robots within "
                       f"0.3 s, worst {worst:.2f} s ({key[0]}, {key[1]}).")
    for kind in ("offline", "live"):
        back = [(st[f"reacquire_{kind}"], key) for key, st in default.items() if not np.isnan(st[f"reacquire_{kind}"])]
        if back:
            worst, key = max(back)
            within = sum(d <= UNSEEN for d, _ in back)
            out.append(f"- Reported again after more than {UNSEEN:g} s out of view, default, {kind}: "
                       f"{within}/{len(back)} robots within {UNSEEN:g} s of being visible again, worst "
                       f"{worst:.2f} s ({key[0]}, {key[1]}).")
        invented = [(st[f"invented_{kind}"], key) for key, st in default.items() if st[f"invented_{kind}"]]
        where = ", ".join(f"{n} ({k[0]}, {k[1]})" for n, k in sorted(invented, reverse=True))
        out.append(f"- Poses more than {UNSEEN:g} s from every frame with a return on the robot, default, {kind}: "
                   f"{sum(n for n, _ in invented)}{': ' + where if where else ''}.")
    moving = [(st["motion_delay_live"], key) for key, st in default.items() if not np.isnan(st["motion_delay_live"])]
    if moving:
        worst, key = max(moving)
        within = sum(d <= 1.0 for d, _ in moving)
        out.append(f"- First live pose after the robot starts moving (more than {100 * MOVED:.0f} cm from where it "
                   f"first stood), default: {within}/{len(moving)} robots within 1 s, worst {worst:.2f} s "
                   f"({key[0]}, {key[1]}).")
    swaps = sum(st["swaps_offline"] for st in default.values())
    switches = sum(st["switches_offline"] for st in default.values())
    out.append(f"- Swapped poses, default, offline: {swaps} over all scenarios; identity switches: {switches}.")
    return out


def sensor_class(name: str) -> str:
    """The issue-11 target class of a scenario: its robot kind and sensor."""
    if name.startswith("avia_"):
        return "drone, rosette LiDAR"
    if name.startswith("spinning_"):
        return "ground robot, spinning LiDAR"
    return "ground robot, ToF"


FIT_TARGETS = {  # class -> (offline RMSE, live RMSE) targets in m (issue 11); max error 5 cm everywhere
    "ground robot, ToF": (0.010, 0.015), "ground robot, spinning LiDAR": (0.020, None),
    "drone, rosette LiDAR": (0.015, None),
}


def fit_verdict(results: dict, scenarios: dict) -> list[str]:
    """Issue 11's figures from the default rows: RMSE per sensor class against its target, the max error
    (5 cm), the mean offset toward the sensor (3 mm) and what the fit changed (against the no-fit rows)."""
    out = []
    rows = {k: st for k, st in results.items() if k[2] == "default"}
    for cls, (off_target, live_target) in FIT_TARGETS.items():
        sel = {k: st for k, st in rows.items() if sensor_class(k[0]) == cls and np.isfinite(st["rmse_offline"])}
        if not sel:
            continue
        within = sum(st["rmse_offline"] <= off_target for st in sel.values())
        worst = max(sel, key=lambda k: sel[k]["rmse_offline"])
        line = (f"- Model fit, {cls}, offline RMSE: {within}/{len(sel)} rows within {100 * off_target:.1f} cm, worst "
                f"{100 * sel[worst]['rmse_offline']:.2f} cm ({worst[0]}, {worst[1]})")
        if live_target is not None:
            lw = sum(st["rmse_live"] <= live_target for st in sel.values())
            line += f"; live {lw}/{len(sel)} within {100 * live_target:.1f} cm"
        out.append(line + ".")
    tracked = {k: st for k, st in rows.items() if np.isfinite(st["max_offline"])}
    if tracked:
        within = sum(st["max_offline"] <= 0.05 for st in tracked.values())
        worst = max(tracked, key=lambda k: tracked[k]["max_offline"])
        out.append(f"- Max error, default, offline: {within}/{len(tracked)} rows within 5 cm, worst "
                   f"{100 * tracked[worst]['max_offline']:.1f} cm ({worst[0]}, {worst[1]}).")
        toward = [st["toward_offline"] for st in tracked.values()]
        out.append(f"- Mean offset toward the sensor, default, offline: {sum(abs(t) < 0.003 for t in toward)}/"
                   f"{len(toward)} rows under 3 mm, mean {1000 * np.mean(toward):+.1f} mm.")
    pairs = [(st["rmse_offline"], results[(k[0], k[1], 'default, no fit')]["rmse_offline"])
             for k, st in rows.items() if (k[0], k[1], "default, no fit") in results]
    pairs = [(a, b) for a, b in pairs if np.isfinite(a) and np.isfinite(b)]
    if pairs:
        out.append(f"- The fit against the model-aware box alone, offline RMSE over {len(pairs)} rows: mean "
                   f"{100 * np.mean([a for a, _ in pairs]):.2f} cm against {100 * np.mean([b for _, b in pairs]):.2f} "
                   f"cm, better in {sum(a < b for a, b in pairs)}.")
    return out


def raw_verdict(results: dict, raw_results: dict) -> list[str]:
    """Issue 13's figures for the raw rows (default profile, filter on, offline): at least 95% of the visible
    frames tracked and an RMSE within 1.3 times the driver-filtered scenario's default row."""
    out = []
    for (name, robot, profile), st in raw_results.items():
        base = results.get((name[:-len(RAW)], robot, "default"))
        if profile != "default" or base is None:
            continue
        ratio = st["rmse_offline"] / base["rmse_offline"]
        ok = st["tracked_offline"] >= 0.95 and ratio <= 1.3
        out.append(f"- {name}, {robot}, default (flying-pixel filter on): tracked {100 * st['tracked_offline']:.1f}% "
                   f"(>= 95%), RMSE {100 * st['rmse_offline']:.2f} cm = {ratio:.2f} x the driver-filtered "
                   f"{100 * base['rmse_offline']:.2f} cm (<= 1.3): {'PASS' if ok else 'FAIL'}.")
    return out
