"""Background removal (paper 3.3): the probabilistic background model, run in the native core."""

from __future__ import annotations

import numpy as np

from rptrack import _core
from rptrack.config import BackgroundConfig


class BackgroundRemoval:
    """Splits each frame into foreground and background; the model's state lives in Rust.

    ``config.matching`` picks the reference code's matching order (``paper``) or Algorithm 1 read
    literally (``default``); ``rust/background.rs`` says how they differ.
    """

    def __init__(self, config: BackgroundConfig):
        self.config = config
        self.model = _core.BackgroundModel(
            corr_dist=config.corr_dist,
            threshold=config.threshold,
            fade_in=config.fade_in,
            fade_out=config.fade_out,
            initial_probability=config.initial_probability,
            matching=config.matching,
        )

    def process(self, points: np.ndarray, stamp: float) -> np.ndarray:
        """Foreground mask of ``points``.

        The first frame (or one after stamps went back) makes the model: with ``matching="nearest"`` it has
        no foreground; with ``"reference"`` only its points farther than ``corr_dist`` from every voxel
        centroid are foreground, as in the reference code.
        """
        return self.model.process(points, stamp)

    def reset(self):
        self.model.reset()

    def __len__(self) -> int:
        return len(self.model)
