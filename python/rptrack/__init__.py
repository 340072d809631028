"""rptrack: motion-capture-grade robot trajectories from the Time-of-Flight sensors a lab already owns."""

from rptrack.config import TrackerConfig
from rptrack.types import Cluster, Pose, RobotModel

__all__ = ["Cluster", "Pose", "RobotModel", "Tracker", "TrackerConfig"]
__version__ = "0.1.0"


def __getattr__(name):
    # The tracker pulls in the native core; importing it lazily keeps `rptrack.config` and friends
    # importable (and their errors readable) even where the extension failed to build.
    if name == "Tracker":
        from rptrack.tracker import Tracker

        return Tracker
    raise AttributeError(f"module 'rptrack' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), "Tracker"])
