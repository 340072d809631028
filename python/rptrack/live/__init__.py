"""Live tracking: streaming sources, a tracking thread with bounded latency, and live outputs."""

from rptrack.live.runner import LiveStats, LiveTracker
from rptrack.live.sources import DriverSource, ReplaySource, StreamFrame

__all__ = ["DriverSource", "LiveStats", "LiveTracker", "ReplaySource", "StreamFrame"]
