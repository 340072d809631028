"""Background removal (paper 3.3): the probabilistic background model, run in the native core."""

from __future__ import annotations

import numpy as np

from rptrack import _core
from rptrack.config import BackgroundConfig


class BackgroundRemoval:
    """Splits each frame into foreground and background; the model's state lives in Rust."""

    def __init__(self, config: BackgroundConfig):
        self.config = config
        self.model = _core.BackgroundModel(
            corr_dist=config.corr_dist,
            threshold=config.threshold,
            fade_in=config.fade_in,
            fade_out=config.fade_out,
            initial_probability=config.initial_probability,
        )

    def process(self, points: np.ndarray, stamp: float) -> np.ndarray:
        """Foreground mask of ``points``; the first frame (or one after stamps went back) has none."""
        return self.model.process(points, stamp)

    def reset(self):
        self.model.reset()

    def __len__(self) -> int:
        return len(self.model)
