"""Sensors: where each sensor is (TF, extrinsics file or the floor), scan integration and merging."""
