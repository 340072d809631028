"""rptrack: motion-capture-grade robot trajectories from the Time-of-Flight sensors a lab already owns."""

__all__ = ["Cluster", "Pose", "RobotModel", "Tracker", "TrackerConfig"]
__version__ = "0.1.0"


def __getattr__(name):
    # Imported on first use: the tracker pulls in the native core, so importing it lazily keeps
    # `rptrack.config` and friends importable (and their errors readable) where the extension failed to
    # build; the configuration and the types pull in pydantic and NumPy, which `rptrack --help` and the
    # command line's start do not need (issue 12: start-up).
    if name == "Tracker":
        from rptrack.tracker import Tracker

        return Tracker
    if name == "TrackerConfig":
        from rptrack.config import TrackerConfig

        return TrackerConfig
    if name in ("Cluster", "Pose", "RobotModel"):
        from rptrack import types

        return getattr(types, name)
    raise AttributeError(f"module 'rptrack' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
