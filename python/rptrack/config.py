"""Every tunable constant of the pipeline, in one typed configuration.

The values of the ``paper`` profile are those of the reference implementation that the paper evaluated
(DESIGN.md section 4), so that the paper's results can be reproduced. The ``default`` profile starts equal to
it and is where improvements beyond the paper go; changing a default there must never change ``paper``.

A configuration can be read from a TOML file whose tables mirror the sections below, e.g.::

    profile = "default"
    [background]
    corr_dist = 0.15
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import tomllib
from pydantic import BaseModel, ConfigDict, Field, model_validator

Profile = Literal["paper", "default"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class InputConfig(_Section):
    """Raw sensor data, per message in its sensor's own frame, before any other stage (see
    :mod:`rptrack.pipeline.flying_pixels`): a range gate, then a flying-pixel filter."""

    max_range: float | None = Field(
        100.0, gt=0, description="Points farther than this from their sensor (m) are dropped: no ToF camera or "
        "lab LiDAR measures them, they are a driver's placeholders for a missing return (1e30, huge values). "
        "None: no gate. Non-finite points are always dropped.",
    )
    flying_pixels: Literal["off", "organised", "all"] = Field(
        "off", description="Drop flying pixels, the ranges a ToF pixel on a depth edge interpolates between the "
        "near and the far surface: 'organised': in clouds with an image grid (width x height), by comparing "
        "each pixel with its eight image neighbours; 'all': also in unorganised clouds, by comparing each point "
        "with its nearest neighbours in view direction; 'off': keep them (reference).",
    )
    max_incidence: float = Field(
        50.0, gt=0, lt=90, description="Two neighbouring pixels belong to one surface when their ranges differ by "
        "no more than a surface seen at this angle from its normal (degrees) allows, plus the range noise. A "
        "pixel with no such neighbour on two opposite sides, and fewer than min_support in all, is a flying "
        "pixel; a surface seen more obliquely still has its neighbours along the other direction.",
    )
    noise_rel: float = Field(0.005, ge=0, description="Range noise (1 sigma) per metre of range.")
    noise_abs: float = Field(0.005, ge=0, description="Range noise (1 sigma) at any range (m).")
    noise_sigmas: float = Field(2.0, gt=0, description="Range noise sigmas that two pixels of one surface may "
                                "differ by, beyond what the incidence allows.")
    min_support: int = Field(3, ge=1, le=8, description="Neighbours of one surface that keep a pixel without "
                             "a pair of them on opposite sides (an edge pixel of a surface).")
    passes: int = Field(2, ge=1, le=8, description="Filter passes; each next pass no longer counts the flying "
                        "pixels found before as neighbours (two interpolated pixels side by side).")
    neighbours: int = Field(8, ge=2, le=32, description="Unorganised clouds: view-direction neighbours "
                            "compared with each point (the eight of an image grid).")


class GroundConfig(_Section):
    """Ground removal (paper 3.2): a RANSAC plane fitted once to the low points, then cut every frame."""

    ground_height: float | None = Field(
        None,
        description="Points below this height (m, input frame) are floor candidates. None: find the floor "
        "level from the first frame's height histogram.",
    )
    ransac_distance: float = Field(0.15, gt=0, description="RANSAC inlier distance (m).")
    removal_distance: float = Field(0.15, gt=0, description="Low points closer than this to the plane are dropped (m).")
    ransac_iterations: int = Field(200, ge=1, description="RANSAC hypotheses tried on the first frame.")
    seed: int = Field(0, ge=0, description="RANSAC seed: the same input gives the same plane.")
    floor_sigmas: float | None = Field(
        None, gt=0, description="Without ground_height: floor candidates reach this many floor-noise sigmas "
        "above the found floor level (2 cm to ransac_distance). None: ransac_distance above it.",
    )
    min_normal_z: float = Field(0.9, ge=0, le=1, description="Warn when the fitted normal's z is below this.")
    outlier_radius: float | None = Field(
        None, gt=0, description="Drop no-ground points with fewer than outlier_min_neighbors others within this "
        "radius (m): flying pixels of ToF cameras on depth edges. None: keep all (reference).",
    )
    outlier_min_neighbors: int = Field(1, ge=0, description="Neighbours a point needs to survive the filter.")
    input_voxel: float | None = Field(
        None, gt=0, description="Optional voxel size (m) applied to every input frame first (paper: 0.02)."
    )


class BackgroundConfig(_Section):
    """Probabilistic background model (paper 3.3, Algorithm 1, Equation 1)."""

    corr_dist: float = Field(0.2, gt=0, description="Radius (m) a background point covers.")
    threshold: float = Field(0.5, ge=0, le=1, description="Points matched to θ <= threshold are foreground.")
    fade_in: float = Field(0.2, ge=0, description="θ gained per second by a matched background point.")
    fade_out: float = Field(0.1, ge=0, description="θ lost per second by an unmatched background point.")
    initial_probability: float = Field(
        0.6, ge=0, le=1, description="θ of the first cloud's points (reference code: threshold + fade_out)."
    )
    matching: Literal["reference", "nearest"] = Field(
        "reference", description="How an input point finds its background point. 'reference' (the reference "
        "code, paper profile): the nearest point of the model as it stood at the frame's start if one is within "
        "corr_dist, and only otherwise this frame's new points, which then only keep it from adding another; new "
        "points get no Eq. 1 update in their own frame; the first frame is matched against its own voxels too. "
        "'nearest' (Algorithm 1 read literally, default profile): the nearest of old and new points; every "
        "point updated; the first frame has no foreground.",
    )
    on_voxels: bool = Field(
        False, description="Match the centroids of the cluster stage's voxels (clusters.voxel) against the model "
        "instead of every no-ground point, each point taking its voxel's answer: the voxels the clusters are grown "
        "on are then made once, and a ToF frame's 45k points are 16k matches. Off (paper profile): every point, "
        "as the reference does.",
    )


class ClusterConfig(_Section):
    """Foreground/background region growing and boxes (paper 3.4)."""

    voxel: float = Field(0.05, gt=0, description="Voxel size (m) of the foreground and the whole cloud.")
    radius: float = Field(0.2, gt=0, description="Region-growing radius (m).")
    min_fg_share: float = Field(0.5, ge=0, le=1, description="Clusters whose foreground share falls below are invalid.")
    box_method: Literal["pca", "min_area"] = Field(
        "pca", description="Yaw-only box: 'pca' (reference) or 'min_area' (rotating calipers on the hull)."
    )
    validity: Literal["early_stop", "component"] = Field(
        "early_stop", description="When min_fg_share is checked. 'early_stop' (reference, paper profile): "
        "after every grown point, and growing stops, invalid, as soon as the share drops below; the points "
        "taken stay taken, so a mostly-foreground object touching a background panel is valid or not depending "
        "on where it is seeded. 'component' (default profile): the whole connected component is grown and its "
        "share decides, for any seed.",
    )


class TrackingConfig(_Section):
    """Continuous clusters and robot selection (paper 3.5, Algorithm 2, Equations 2-5)."""

    assignment: Literal["stable", "global"] = Field(
        "stable", description="'stable': each cluster takes its best track, displacing a worse holder (Algorithm 2, "
        "made order-independent), and each robot in turn its best free track (reference). 'global': clusters to "
        "tracks and tracks to robots by a minimum-cost assignment over all pairs at once.",
    )
    keep_bonus: float = Field(
        0.05, ge=0, description="With 'global': the model error of a robot's current track is lowered by this when "
        "robots are assigned, so that two tracks of about equal error do not swap the robot from frame to frame.",
    )
    robot_shape_weight: float = Field(
        0.0, ge=0, description="A robot's track prefers clusters shaped like its model: this times a cluster's model "
        "error is added to its error against the robot's track when clusters are assigned (0: reference). Where a "
        "robot and a person split after walking past each other, the robot's track then follows the robot.",
    )
    robot_max_shape_error: float | None = Field(
        None, gt=0, description="A robot's track takes no cluster whose model error against the robot reaches this "
        "(None: any, reference): a merge with a person, or a wall grown from the robot as it leaves through a door, "
        "then starts a track of its own instead of carrying the robot's away.",
    )
    selection_history: int | None = Field(
        None, ge=1, description="Robots are selected on the mean model error of a track's last this many clusters "
        "(None: all of model_error_history, reference). A short window lets a track that has become something "
        "else (it followed a person after a merge) lose the robot within seconds.",
    )
    floor_match: bool = Field(
        False, description="A cluster is also compared with the robot models as if its box reached down to the "
        "floor, and the better fit counts: a sensor close above a ground robot sees only its top (reference: off).",
    )
    min_box_dim: float = Field(0.05, gt=0, description="Box dimensions are clamped to at least this (m).")
    max_model_error: float = Field(0.5, gt=0, description="A track is the robot only below this mean model error.")
    point_weighted_error: bool = Field(
        False, description="A track's mean model error weighs each of its clusters by its number of points: the "
        "box of a few returns (a sparse LiDAR's scan line across a far drone) says less of the robot's shape "
        "than a whole view, and a stretch of them does not unmake a robot (reference: False, a plain mean).")
    acquire_max_error: float | None = Field(
        None, gt=0, description="A track is the robot only if at least one of its clusters fitted the model below "
        "this error (it showed the robot's whole shape once); None: any track (reference). Pieces of a long "
        "static edge, which a sparse LiDAR shows one at a time, each fit a small robot loosely but never closely.")
    max_continuous_error: float = Field(0.5, gt=0, description="A cluster joins a track only below this error.")
    model_error_history: int = Field(64, ge=1, description="Model errors kept per track for the mean.")
    sparse_points: int = Field(8, ge=0, description="Clusters with fewer points are sparse.")
    sparse_max_distance: float | None = Field(
        None, gt=0, description="A sparse cluster updates the robot only this close to it (m); None: anywhere "
        "within the continuous error (reference). A single noise point matches any cube-like robot's aspect.",
    )
    robot_min_point_share: float | None = Field(
        None, gt=0, le=1, description="A cluster with fewer points than this share of the robot track's usual count "
        "(median) is not the robot: given to the robot's track it only keeps the track alive where it is, and it is "
        "not taken when re-finding (None: any, reference). Stray points where a robot left the view through a door "
        "then cannot walk its track away.",
    )
    fill_span: float | None = Field(
        None, gt=0, description="Offline (smoothed) trajectories: a robot is also looked for, from its known box, in "
        "the frames next to its measurements in which it was not reported, forward while it is found and backward "
        "over at most this many seconds of kept clouds (None: off, reference). A robot standing in view from the "
        "start is then reported from the first frame, and a robot hidden for a frame or two keeps its poses "
        "(rptrack.tracking.fill).",
    )
    motion_compensation: bool = Field(
        False, description="A cloud whose points carry measurement times (an integrated LiDAR window, a "
        "sweep) has the points on each moving robot's path moved by the robot's filtered velocity times their "
        "age, to where they were at the cloud's stamp: a robot is not smeared over the window "
        "(rptrack.tracking.deskew; reference: off).",
    )
    own_motion: bool = Field(
        False, description="With motion_compensation: a robot-sized cluster of such a cloud that no track "
        "compensates (a drone taking off, a robot before its track knows its velocity) has its velocity taken "
        "from its own points, the slope of their positions against their measurement times, and is compensated "
        "with it before it is matched (rptrack.tracking.deskew.own_movers; reference: off).",
    )
    shape_search: bool = Field(
        False, description="While a robot has no track, the whole no-ground cloud (not only the foreground) is "
        "clustered and the clusters matched against its model: a robot standing in view from the start (part of "
        "the first frame's background) or one that never moves is found by its shape, once one cluster fits the "
        "model clearly better than every other (search_max_error, search_margin) in search_frames frames in a "
        "row at the same place (reference: off; a robot is found only once it moves).",
    )
    partial_views: bool = Field(
        False, description="A cluster of a ground robot that lies within its model's extents is also compared with "
        "the part of the model the sensors can see where it stands (a spinning LiDAR level with a round robot sees "
        "the near half of its side, not its top), and counts with that error where it is lower, for the robot's "
        "tracks, its selection, the shape search, re-finding and the fill (rptrack.tracking.partial); and where "
        "the robot's cluster merged with something beside it that rises above it (a chair, a table leg), its own "
        "points in the model's box where it is predicted are taken (rptrack.tracking.parts). Needs the sensors' "
        "positions (reference: off).",
    )
    partial_tolerance: float = Field(
        0.05, ge=0, description="How far (m) a part's extents may exceed the model's sides and height (range noise).")
    search_max_error: float = Field(0.25, gt=0, description="A cluster found by shape fits the model below this.")
    search_margin: float = Field(
        0.1, ge=0, description="... and every other cluster fits it at least this much worse (else it is ambiguous: "
        "a robot-sized box beside the robot is reported as neither).")
    search_frames: int = Field(3, ge=1, description="Frames in a row the same cluster must win the shape search.")
    fill_margin: float = Field(
        0.1, ge=0, description="Crop margin (m) around the neighbouring frame's box when filling (refind_margin is "
        "for a robot lost for longer).")
    fill_max_shape_error: float = Field(
        0.5, gt=0, description="A cluster found while filling must fit the robot's model below this error.")
    fill_hold: float = Field(
        0.0, ge=0, description="Scanning LiDARs (clouds with measurement times): the fill passes over frames that "
        "show the robot only in part (points where it can be, but no cluster shaped like it: a sparse window) or, "
        "for at most 0.5 s, nothing, for up to this long (s) from its last measurement, and goes on beyond them "
        "(0: it stops at the first frame it does not find the robot in, as it always does for cameras).")
    fill_max_speed: float = Field(
        3.0, gt=0, description="A cluster found while filling lies at most this speed (m/s) times the time from the "
        "neighbouring measurement away from it.")
    drop_after: float = Field(5.0, gt=0, description="A track not updated for this long (s) is dropped.")
    validation_time: float = Field(2.0, ge=0, description="A track is valid after being seen this long (s).")
    max_missed_frames: int = Field(1, ge=0, description="Frames a track may miss while being validated.")
    validation_max_gap: float | None = Field(
        None, gt=0, description="Instead of max_missed_frames: a track being validated is dropped once it was not "
        "updated for longer than this (s), however often it missed a frame before. A rosette's short window "
        "shows a small robot only in part, or not at all, every other frame; frames whose cloud has no point "
        "where the track lies do not count as missed either way (reference: None, max_missed_frames).")
    refind_margin: float = Field(0.25, ge=0, description="Crop margin (m) around a lost robot's box to re-find it.")
    refind_voxel: float = Field(0.05, gt=0, description="Voxel (m) of the crop searched when re-finding.")
    refind_max_dist: float = Field(
        0.2, gt=0, description="Largest distance from the last centre to the crop's nearest point."
    )
    refind_squared_distance: bool = Field(
        True, description="Compare the squared distance with refind_max_dist, as the reference code does."
    )


class RefineConfig(_Section):
    """Position refinement on the full-resolution no-ground cloud (paper 3.5, last paragraph)."""

    enabled: bool = True
    radius: float = Field(0.2, gt=0, description="Region-growing radius (m) on the full-resolution cloud.")
    crop_margin: float = Field(
        0.25, ge=0, description="Growing is limited to the downsampled box inflated by this (m), which bounds cost."
    )
    floor_contact: float | None = Field(
        None, gt=0, description="A robot whose box reaches within this (m) of the floor cut stands on the floor: "
        "its height is then the floor's plus half the model's height, instead of the centre of the visible part "
        "above the cut (which sits high: the cut takes the lowest centimetres, the sensor sees the top). None: the "
        "box centre (reference).",
    )
    centring: Literal["box", "model", "fit"] = Field(
        "box", description="'box': the centre of the box of the seen points (reference). 'model': the model's box "
        "laid against the faces the sensors see, so a partly seen robot's centre is not pulled toward the sensor. "
        "'fit': from there, the model's surface fitted to the points (pipeline.shape_fit), which also removes the "
        "pull of range noise on the seen extremes and gives the heading axis of a box-shaped robot.",
    )
    sensor: Literal["auto", "tof", "lidar"] = Field(
        "auto", description="With 'fit': the sensor kind whose range noise weights the points (ToF: [input] "
        "noise_rel and noise_abs, the flying-pixel filter's, by default 0.5 % + 5 mm; LiDAR: 2 cm at any "
        "range). 'auto': what a recording's main sensor shows (a camera's image grid: ToF; else LiDAR); ToF "
        "for clouds given to Tracker.process directly.",
    )
    noise_rel: float | None = Field(None, ge=0, le=0.2, description="With 'fit': range noise per metre of range "
                                    "(None: the sensor kind's).")
    noise_abs: float | None = Field(None, ge=0, le=0.5, description="With 'fit': range noise at zero range (m) "
                                    "(None: the sensor kind's).")
    fit_huber: float = Field(1.345, gt=0, description="With 'fit': residuals beyond this many noise widths count "
                             "linearly, not squared (Huber).")
    fit_cutoff_sigmas: float = Field(4.0, gt=0, description="With 'fit': points farther than this many noise widths "
                                     "(and fit_min_cutoff) from every seen part of the surface are ignored.")
    fit_min_cutoff: float = Field(0.02, ge=0, description="With 'fit': the smallest such distance (m): a robot is "
                                  "not exactly its datasheet shape.")
    fit_min_points: int = Field(10, ge=3, description="With 'fit': fewer points keep the model-aware box.")
    fit_max_points: int = Field(500, ge=10, description="With 'fit': larger clusters are fitted on an even "
                                "subsample of this many points (about 0.7 ms; 2000 points gave the same RMSE on the "
                                "accuracy set's ToF and spinning-LiDAR Turtlebots and cart, 300 within 0.02 cm).")
    fit_min_inlier_share: float = Field(0.3, ge=0, le=1, description="With 'fit': a fit with fewer of the points "
                                        "near the surface is not used (the cluster is not the robot's shape).")
    fit_max_residual: float = Field(1.0, gt=0, description="With 'fit': a robot whose recent fits leave a median "
                                    "RMS residual above this many noise widths is not its model's surface (the "
                                    "model only bounds it): it keeps the model-aware box. A robot that is its "
                                    "surface leaves about 0.6 with the sensor's noise as configured (so a sensor "
                                    "up to 1.6 times noisier passes: set noise_rel/noise_abs for a noisier one); "
                                    "a drone's box 1.1-1.7, a humanoid's 1.7-1.8 whatever the noise.")
    full_shift_angle: float = Field(
        20.0, gt=0, le=90, description="With 'model': sensors looking this many degrees or more off an axis' "
        "perpendicular see only its near face; closer to the perpendicular the missing part is added in part.",
    )


class MotionConfig(_Section):
    """Motion model of each robot: heading, a constant-velocity Kalman filter and, offline, an RTS smoother."""

    filter: bool = Field(False, description="Filter positions with a constant-velocity Kalman filter (reference: "
                         "raw positions). Velocities are then reported too.")
    smooth: bool = Field(True, description="Offline: replace the forward filter's poses by the RTS smoother's "
                         "once the recording is done (ground truth is made offline; both directions help).")
    accel_std: float = Field(0.3, gt=0, description="White-noise acceleration of the motion model (m/s^2).")
    vertical_accel_std: float | None = Field(
        1.0, gt=0, description="White-noise vertical acceleration of a robot once it has been measured in the "
        "air (m/s^2; unset: accel_std): a drone taking off or landing accelerates up and down far more than "
        "accel_std allows. A ground robot keeps accel_std (its height is the floor's).",
    )
    base_std: float = Field(0.01, gt=0, description="Measurement noise floor of a position (m).")
    point_std: float = Field(0.1, ge=0, description="Measurement noise per point: point_std / sqrt(points) (m).")
    fit_std: float = Field(0.6, ge=0, description="Measurement noise per unit of model error above the robot's "
                           "usual (m): a box that suddenly fits much worse (a merge, an occlusion) counts less.")
    gate_probability: float = Field(0.999, gt=0, lt=1, description="Chi-square gate on the innovation: "
                                    "measurements outside are rejected as jumps.")
    max_rejects: int = Field(5, ge=1, description="Consecutive rejected measurements after which the filter "
                             "restarts on the measurement (the robot really is there).")
    max_gap: float = Field(1.0, gt=0, description="A robot unseen this long (s) starts a new filter segment.")
    init_velocity_std: float = Field(1.0, gt=0, description="Velocity uncertainty of a new segment (m/s).")
    maneuver_gain: float = Field(
        1.0, ge=1, description="Offline: the smoother multiplies the process noise by this around an abrupt stop "
        "or start (a drone stopping dead at the end of a line), where the forward filter's normalised innovations "
        "run high for maneuver_window updates in a row, so that the smoothed path follows the stop instead of "
        "rounding it off; elsewhere it smooths as before (rptrack.tracking.maneuver; reference: 1, off). The "
        "live filter is not changed.",
    )
    maneuver_window: int = Field(3, ge=1, description="Updates in a row whose mean squared normalised "
                                 "innovation per axis is compared with maneuver_threshold.")
    maneuver_threshold: float = Field(20.0, gt=0, description="Mean squared normalised innovation (horizontal), "
                                      "in units of the robot's own median one, above which a window of "
                                      "maneuver_window updates counts as a manoeuvre.")
    maneuver_lead: int = Field(2, ge=0, description="Steps before a manoeuvre's window that get the raised "
                               "process noise too (the stop began before the innovations showed it).")
    maneuver_span: int = Field(5, ge=1, description="Steps each side of a manoeuvre whose residuals count in "
                               "maneuver_min_ratio's test.")
    maneuver_min_ratio: float = Field(
        1.5, ge=1, description="A manoeuvre is kept only where the smoother with the raised process noise leaves "
        "this many times smaller squared residuals to the measurements around it than the plain one: runs of "
        "bad measurements raise the innovations too, but are not followed much better.")
    heading: Literal["box", "model"] = Field(
        "box", description="'box': the yaw of the box's first axis (reference). 'model': the robot's heading, "
        "from the box, the model's length/width and the direction of motion (see pipeline.model_fit).",
    )
    yaw_std: float = Field(0.05, gt=0, description="Noise of a measured heading (rad).")
    yaw_accel_std: float = Field(1.0, gt=0, description="White-noise angular acceleration of the heading (rad/s^2).")
    min_speed: float = Field(0.05, ge=0, description="Slower motion says nothing about the heading (m/s).")
    rectangular_ratio: float = Field(1.1, ge=1, description="Model length/width from which the box's long side "
                                     "gives the heading's axis.")
    trust_threshold: float = Field(0.6, ge=-1, le=1, description="Median agreement cos(4 (box yaw - motion)) above "
                                   "which the box's axes are used for the heading (never for round robots).")


class TrackerConfig(_Section):
    """The whole pipeline's configuration. ``TrackerConfig(profile="paper")`` reproduces the reference."""

    profile: Profile = "default"
    input: InputConfig = Field(default_factory=InputConfig)
    ground: GroundConfig = Field(default_factory=GroundConfig)
    background: BackgroundConfig = Field(default_factory=BackgroundConfig)
    clusters: ClusterConfig = Field(default_factory=ClusterConfig)
    tracking: TrackingConfig = Field(default_factory=TrackingConfig)
    refine: RefineConfig = Field(default_factory=RefineConfig)
    motion: MotionConfig = Field(default_factory=MotionConfig)
    restart_after: float = Field(
        1.0, gt=0, description="A stamp this many seconds (or more) earlier than the previous frame's starts the "
        "background model, the tracks and the filters anew (a replayed or looped recording); a smaller step back "
        "(clock jitter, messages of two sensors out of order) is warned about and the frame taken as simultaneous "
        "with the previous one.",
    )
    threads: int = Field(
        0, ge=0, le=256, description="Threads of the per-point kernels (background matching, voxel grids, "
        "floor cut, boxes): 0 every core, 1 none beside the caller's (the single-threaded path). The results "
        "do not depend on it.",
    )

    @model_validator(mode="before")
    @classmethod
    def _apply_profile(cls, data):
        """Fill the sections from the profile's values; explicitly given values win."""
        if not isinstance(data, dict):
            return data
        profile = data.get("profile", "default")
        base = PROFILES.get(profile)
        if base is None:
            return data  # pydantic reports the bad literal
        merged = {k: dict(v) for k, v in base.items()}
        for key, value in data.items():
            if key in merged and isinstance(value, dict):
                merged[key].update(value)
            else:
                merged[key] = value
        return merged

    @classmethod
    def from_toml(cls, path: str | Path, profile: Profile | None = None) -> TrackerConfig:
        """Read a configuration file; ``profile`` (e.g. from the command line) overrides the file's."""
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
        if profile is not None:
            data["profile"] = profile
        return cls(**data)


# Section overrides per profile, on top of the field defaults (which are the reference's constants).
PROFILES: dict[str, dict[str, dict]] = {
    "paper": {},
    "default": {
        # Raw ToF cameras (no driver filter) return many flying pixels on depth edges; a robot's box then
        # reaches along the view rays and no longer fits its model.
        "input": {"flying_pixels": "organised"},
        # Cut the floor just above its noise: a 0.15 m cut removes the lower part of a ground robot and
        # lifts its box centre by several centimetres.
        "ground": {"floor_sigmas": 4.0},
        # Algorithm 1 read literally (the nearest of old and new points) rather than the reference's order:
        # the two measured equal on the accuracy set (mean RMSE 2.36 cm, two seeds, whole-component
        # validity), and the literal reading tracked the Tello flight in a few more frames (seed 0: 75%
        # against 73%). Matched on the cluster stage's voxels, not every point: a ToF frame's 45k matches become
        # 16k and the voxels are made once (a frame 6.8 -> 5.6 ms, two cores shared); the accuracy set the same
        # (every verdict; 35 rows within 0.02 cm offline, 0.12 cm live).
        "background": {"matching": "nearest", "on_voxels": True},
        # The minimum-area rectangle's sides follow a rectangular robot's sides (PCA axes tilt toward the
        # longer seen face), which is what its heading is read from.
        # A cluster's validity is its whole connected component's foreground share, whatever its seed: the
        # reference's early stop makes a robot touching a panel valid or not by which voxel seeds it.
        "clusters": {"box_method": "min_area", "validity": "component"},
        # Floor noise left by the lower cut makes single-point clusters, whose clamped box matches a
        # cube-like robot's aspect ratio: they must not pull the robot's track away.
        # Global assignment keeps identities where several robots (or a robot and a person) meet; with the
        # model error and the motion gate guarding selection, 0.6 s of validation (3 ToF frames) is enough.
        "tracking": {"sparse_max_distance": 0.25, "assignment": "global", "validation_time": 0.6,
                     "validation_max_gap": 0.3, "point_weighted_error": True,
                     "robot_shape_weight": 1.0, "robot_max_shape_error": 0.8, "acquire_max_error": 0.2,
                     "floor_match": True, "fill_span": 8.0, "fill_hold": 1.0,
                     "shape_search": True, "motion_compensation": True, "own_motion": True, "partial_views": True,
                     "robot_min_point_share": 0.1},
        "refine": {"floor_contact": 0.1, "centring": "fit"},
        # Ground truth wants positions without frame-to-frame noise and jumps, a heading and velocities.
        # ... and a smoother that follows a drone's dead stop or a robot's corner (tracking.maneuver).
        "motion": {"filter": True, "heading": "model", "maneuver_gain": 30.0},
    },
}
