"""The training loss: the paper's Chamfer distance (mean unsquared nearest-neighbour distance
both ways, summed) scaled by ``alpha = 100``, and optional even-coverage terms (sliced
optimal transport, repulsion) that the Chamfer distance lacks: it is blind to how densely
the output covers each part of the surface.

Two implementations with the same value and gradient:

* :func:`chamfer_kdtree`: nearest neighbours found without autograd by a KD-tree per sample
  (scipy), then the distances recomputed with autograd on the gathered pairs. The gradient
  of a min over points is the gradient of the selected pair, so this is exact (ties aside).
  About 20 x faster than brute force on a CPU for 2048 x 2048 points.
* :func:`chamfer_brute_force`: ``torch.cdist`` and ``min``; the fast one on a GPU.

:func:`chamfer_loss` picks by the tensors' device.
"""

from __future__ import annotations

import numpy as np
import torch

from actor_drake.pointcloud import nearest_neighbours

#: The paper's loss weight: L_rec = alpha * L_CD ("set empirically" for stability).
CHAMFER_ALPHA = 100.0

# Avoids the infinite gradient of ||d|| at d = 0 (a predicted point exactly on a target).
_EPS = 1e-12


def _pair_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.sqrt(((a - b) ** 2).sum(dim=-1) + _EPS)


def _nearest_indices(queries: np.ndarray, references: np.ndarray) -> np.ndarray:
    """Index into each ``references[b]`` of the nearest point to every ``queries[b]``."""
    return np.stack([nearest_neighbours(ref, q)[1] for q, ref in zip(queries, references)])


def chamfer_kdtree(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample Chamfer distance ``(B,)`` of ``(B, P, 3)`` and ``(B, Q, 3)`` clouds."""
    with torch.no_grad():
        pred_np = prediction.detach().cpu().double().numpy()
        target_np = target.detach().cpu().double().numpy()
        to_target = torch.as_tensor(_nearest_indices(pred_np, target_np), device=prediction.device)
        to_pred = torch.as_tensor(_nearest_indices(target_np, pred_np), device=prediction.device)
    batch = torch.arange(prediction.shape[0], device=prediction.device)[:, None]
    forward = _pair_distances(prediction, target[batch, to_target]).mean(dim=1)
    backward = _pair_distances(target, prediction[batch, to_pred]).mean(dim=1)
    return forward + backward


def chamfer_brute_force(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-sample Chamfer distance ``(B,)`` from the full distance matrix."""
    squared = torch.cdist(prediction, target, compute_mode="donot_use_mm_for_euclid_dist") ** 2
    distances = torch.sqrt(squared + _EPS)
    return distances.min(dim=2).values.mean(dim=1) + distances.min(dim=1).values.mean(dim=1)


def chamfer_loss(prediction: torch.Tensor, target: torch.Tensor, alpha: float = CHAMFER_ALPHA,
                 method: str = "auto") -> torch.Tensor:
    """The reconstruction loss ``alpha * mean_b CD(prediction_b, target_b)``.

    ``method``: ``"kdtree"``, ``"cdist"``, or ``"auto"`` (KD-tree on the CPU, cdist on a GPU)."""
    if method == "auto":
        method = "kdtree" if prediction.device.type == "cpu" else "cdist"
    if method == "kdtree":
        per_sample = chamfer_kdtree(prediction, target)
    elif method == "cdist":
        per_sample = chamfer_brute_force(prediction, target)
    else:
        raise ValueError(f"method must be 'auto', 'kdtree' or 'cdist', got {method!r}")
    return alpha * per_sample.mean()


def sliced_wasserstein(prediction: torch.Tensor, target: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """Per-sample sliced 1-Wasserstein distance ``(B,)`` between clouds of equal size: the
    mean over ``directions`` ``(3, K)`` (unit columns) of the mean absolute difference of the
    sorted projections. Optimal transport along each direction, so unlike the Chamfer
    distance it also compares how densely the two clouds cover each region."""
    if prediction.shape[1] != target.shape[1]:
        raise ValueError(f"sliced Wasserstein needs clouds of equal size, got {prediction.shape[1]} "
                         f"and {target.shape[1]} points")
    # (B, K, P): each direction's projections contiguous, sorted along the points.
    projected_prediction = _sorted_rows((prediction @ directions).transpose(1, 2).contiguous())
    with torch.no_grad():
        projected_target = _sorted_rows((target @ directions).transpose(1, 2).contiguous())
    return (projected_prediction - projected_target).abs().mean(dim=(1, 2))


def _sorted_rows(values: torch.Tensor) -> torch.Tensor:
    """``values`` sorted along the last dimension, differentiable where they need a gradient.
    On the CPU NumPy sorts (several times faster than torch there): the values alone when no
    gradient is needed, else gathered by NumPy's order, which is also the gradient of a sort
    (ties aside, which carry none)."""
    if values.device.type != "cpu":
        return torch.sort(values, dim=-1).values
    if not values.requires_grad:
        return torch.from_numpy(np.sort(values.numpy(), axis=-1))
    order = np.argsort(values.detach().numpy(), axis=-1)
    return torch.gather(values, -1, torch.from_numpy(order))


def random_directions(count: int, generator: torch.Generator, device=None) -> torch.Tensor:
    """``(3, count)`` unit vectors drawn uniformly on the sphere."""
    directions = torch.randn(3, count, generator=generator)
    return (directions / directions.norm(dim=0, keepdim=True)).to(device)


def repulsion(prediction: torch.Tensor, radius: float, neighbours: int = 8) -> torch.Tensor:
    """Per-sample repulsion ``(B,)`` (PU-Net's): the mean over points of
    ``-d exp(-d^2 / radius^2)`` summed over each point's ``neighbours`` nearest others;
    its gradient pushes apart points closer than ``radius / sqrt(2)``."""
    with torch.no_grad():
        points = prediction.detach().cpu().double().numpy()
        indices = np.stack([nearest_neighbours(p, p, k=neighbours + 1)[1][:, 1:] for p in points])
        indices = torch.as_tensor(indices, device=prediction.device)
    batch = torch.arange(prediction.shape[0], device=prediction.device)[:, None, None]
    distances = _pair_distances(prediction[:, :, None, :], prediction[batch, indices])
    return (-distances * torch.exp(-(distances / radius) ** 2)).sum(dim=2).mean(dim=1)


__all__ = ["CHAMFER_ALPHA", "chamfer_brute_force", "chamfer_kdtree", "chamfer_loss", "random_directions",
           "repulsion", "sliced_wasserstein"]
