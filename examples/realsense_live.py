"""Live tracking from an Intel RealSense depth camera with rptrack's driver API (pyrealsense2 is not a
dependency of rptrack: `pip install pyrealsense2`).

    python examples/realsense_live.py --model turtlebot --out live.tum

The camera's points are in its optical frame (x right, y down, z forward). Give the camera's pose in the
room with --pose x,y,z,roll,pitch,yaw (metres, degrees) so that the tracker gets z-up clouds; the floor is
then at z = 0 if the pose is measured from the floor.
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
from scipy.spatial.transform import Rotation

from rptrack import Tracker, TrackerConfig
from rptrack.live import DriverSource, LiveTracker
from rptrack.live.sinks import TumSink
from rptrack.models import parse_model
from rptrack.sensors.transforms import make_transform


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--out", default="live.tum")
    ap.add_argument("--pose", default="0,0,2.5,-120,0,0", help="camera pose x,y,z,roll,pitch,yaw (m, deg)")
    args = ap.parse_args()
    import pyrealsense2 as rs  # imported here: the example's only extra dependency

    x, y, z, roll, pitch, yaw = (float(v) for v in args.pose.split(","))
    pose = make_transform([x, y, z], rotation=Rotation.from_euler("xyz", [roll, pitch, yaw], degrees=True).as_matrix())
    model = parse_model(args.model)

    pipeline = rs.pipeline()
    config = rs.config()
    config.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 15)
    pipeline.start(config)
    pc = rs.pointcloud()
    source = DriverSource(topic="realsense", frame_id="camera_depth_optical_frame")

    def grab():
        try:
            while True:
                frames = pipeline.wait_for_frames()
                depth = frames.get_depth_frame()
                stamp = time.time()  # RealSense stamps are in ms on the host clock with global time on
                pts = np.asanyarray(pc.calculate(depth).get_vertices()).view(np.float32).reshape(-1, 3)
                pts = pts[pts[:, 2] > 0]  # no return: (0, 0, 0)
                source.push(pts, stamp)
        finally:
            pipeline.stop()
            source.close()

    threading.Thread(target=grab, daemon=True).start()
    runner = LiveTracker(Tracker([model], TrackerConfig()), source, [source.topic], {source.topic: pose},
                         sinks=[TumSink({model.name: args.out})], on_status=lambda s: print(s.line()))
    try:
        runner.run()
    except KeyboardInterrupt:
        print("stopped:", runner.stats.line())


if __name__ == "__main__":
    main()
