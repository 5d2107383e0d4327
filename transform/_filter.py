"""One Kalman filter per feature: a static 3-D position observed directly (design §2).

State x = the feature's world position; F = I and Q = 0 (the object does not move on its own);
H = I. Each update takes that observation's measurement covariance, so mu is the inverse-covariance
weighted mean of the history and Sigma shrinks with every observation. Filtering happens in the
world frame because the camera pose is known exactly and the object frame is itself estimated
from the features; perception re-expresses mu and Sigma in the object frame for output.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter


class PositionFilter:
    def __init__(self, position: np.ndarray, covariance: np.ndarray) -> None:
        kf = KalmanFilter(dim_x=3, dim_z=3)
        kf.F = np.eye(3)
        kf.H = np.eye(3)
        kf.Q = np.zeros((3, 3))
        kf.x = np.asarray(position, dtype=np.float64).reshape(3, 1).copy()
        kf.P = np.asarray(covariance, dtype=np.float64).copy()
        self._kf = kf
        self.count = 1

    def update(self, position: np.ndarray, covariance: np.ndarray) -> None:
        self._kf.predict()
        self._kf.update(np.asarray(position, dtype=np.float64).reshape(3, 1), R=covariance)
        self.count += 1

    @property
    def mean(self) -> np.ndarray:
        return self._kf.x.reshape(3).copy()

    @property
    def covariance(self) -> np.ndarray:
        # filterpy's Joseph-form update keeps P symmetric up to rounding; make it exact.
        p = self._kf.P
        return (p + p.T) / 2.0
