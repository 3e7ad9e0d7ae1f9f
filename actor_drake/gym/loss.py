"""The touch environment's prediction loss: the package's own Chamfer distance
(actor_drake.reconstruction.losses, the network's training loss), as an ap_gym LossFn."""

from __future__ import annotations

import numpy as np
import torch
from ap_gym import LossFn

from actor_drake.reconstruction.losses import CHAMFER_ALPHA, chamfer_brute_force, chamfer_kdtree


class ChamferLossFn(LossFn):
    """``alpha * CD(prediction, target)`` per sample (``batch_shape``), the Chamfer distance
    in metres (mean unsquared nearest-neighbour distance both ways, summed) scaled by the
    network's loss weight (``CHAMFER_ALPHA`` = 100: a 5 mm reconstruction loses 0.5).
    Differentiable in torch (a KD-tree finds the pairs on the CPU, cdist on a GPU; the same
    value and gradient); ``numpy`` runs it without a gradient. Metrics: ``chamfer_m``."""

    def __init__(self, alpha: float = CHAMFER_ALPHA):
        self.alpha = float(alpha)

    def torch(self, prediction, target, batch_shape: tuple[int, ...] = (), rng=None) -> torch.Tensor:
        prediction = torch.as_tensor(prediction)
        target = torch.as_tensor(target, dtype=prediction.dtype, device=prediction.device)
        flat_prediction = prediction.reshape(-1, *prediction.shape[len(batch_shape):])
        flat_target = target.reshape(-1, *target.shape[len(batch_shape):])
        chamfer = chamfer_kdtree if prediction.device.type == "cpu" else chamfer_brute_force
        return (self.alpha * chamfer(flat_prediction, flat_target)).reshape(batch_shape)

    def numpy(self, prediction, target, batch_shape: tuple[int, ...] = (), rng=None) -> np.ndarray:
        with torch.no_grad():
            loss = self.torch(torch.from_numpy(np.asarray(prediction, dtype=np.float64)),
                              torch.from_numpy(np.asarray(target, dtype=np.float64)), batch_shape)
        return loss.numpy().astype(np.float32)

    def numpy_loss_and_metrics(self, prediction, target, batch_shape=(), rng=None):
        loss = self.numpy(prediction, target, batch_shape, rng)
        return loss, {"chamfer_m": loss / np.float32(self.alpha)}

    def _lower_bound(self) -> float:
        return 0.0
