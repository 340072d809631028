"""``rptrack track --start-at NAME=X,Y``: which of several identical robots is which (issue 17).

Robots of one model (``--model turtlebot:3``) have the same box; the tracker tells them apart by their
motion, but which *name* goes to which robot needs something outside the recording: where each starts.
Without it the names go in the order the tracker first sees the robots (robots seen in the same frame by
their x, then y), and the run says so.
(``--start`` was taken: it skips the first seconds of a recording.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rptrack.tracking.fleet import fleet_names
from rptrack.types import RobotModel

__all__ = ["naming_line", "parse_start_at"]


def parse_start_at(items: Sequence[str] | None) -> dict[str, tuple[float, float]]:
    """``["turtlebot_1=1.2,0.5", ...]`` -> ``{"turtlebot_1": (1.2, 0.5)}``; a ValueError saying what is wrong
    with a malformed item or a name given twice (the names are checked against the models by the tracker)."""
    out: dict[str, tuple[float, float]] = {}
    for item in items or ():
        name, sep, xy = item.partition("=")
        name = name.strip()
        parts = xy.split(",")
        try:
            x, y = (float(p) for p in parts) if sep and len(parts) == 2 else (math.nan, math.nan)
        except ValueError:
            x = y = math.nan
        if not name or not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"--start-at takes NAME=X,Y (metres, in the output frame), got {item!r}")
        if name in out:
            raise ValueError(f"--start-at gives {name} twice")
        out[name] = (x, y)
    return out


def naming_line(models: Sequence[RobotModel], starts: dict) -> str | None:
    """The run's statement of how several robots of one model were named (None without such robots)."""
    fleet = [m.name for m in models if m.name in fleet_names(models)]
    if not fleet:
        return None
    free = [n for n in fleet if n not in starts]
    if not free:
        return f"identical robots {', '.join(fleet)}: named by their --start-at positions"
    how = "named in the order the tracker first saw them (seen together: by x, then y)"
    if len(free) < len(fleet):
        how = f"{', '.join(n for n in fleet if n in starts)} by --start-at, the others {how}"
    return f"identical robots {', '.join(fleet)}: {how} (--start-at NAME=X,Y fixes which is which)"
