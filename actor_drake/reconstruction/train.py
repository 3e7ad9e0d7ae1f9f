"""Training of :class:`~actor_drake.reconstruction.network.ActorNet` on the synthetic dataset,
single-process or data-parallel through ``torch.distributed`` (launched by ``torchrun``).

Optimiser and schedule follow the paper: Adam (learning rate 1e-4, beta1 = "momentum" 0.9),
batch 8, loss ``100 x Chamfer`` against the full cloud, batch-norm decay scheduled from 0.5
to 0.99 over 2e5 steps. TensorFlow's BN ``decay`` is the weight of the OLD running average;
PyTorch's ``momentum`` is the weight of the NEW batch statistic, so ``momentum = 1 - decay``
(here scheduled linearly from 0.5 down to 0.01).

An optional step decay of the learning rate (``lr_drop_steps``, ``lr_drop_factor``) is not
the paper's (its default is none); it is set on the optimiser every step, so a run resumed
with an extended schedule follows it.

Because a short run ends with a BN decay far below 0.99 (running statistics dominated by
the last few batches), :func:`export_weights` recomputes the running statistics as an
exact average over many training batches (``momentum=None``) before saving; this changes
no learned parameter.

Distributed: every rank draws its batches from its own shard of the training instances
(instance ``i`` belongs to rank ``i % world_size``), so the effective batch is
``world_size x batch_size``; gradients are averaged by DistributedDataParallel (gloo on a
CPU, nccl on GPUs) and rank 0 validates, logs and checkpoints. Batch ``k`` of rank ``r`` is
generated from the seed ``(seed, r, k)``, so a resumed run sees the same data as an
uninterrupted one. Launch, e.g. on two GPUs::

    torchrun --nproc_per_node 2 -m actor_drake train --out runs/ddp --device cuda
"""

from __future__ import annotations

import json
import os
import queue
import threading
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from actor_drake.errors import CheckpointError, ConfigError, InputWarning
from actor_drake.files import atomic_path, make_dir, stale_temporaries, write_text
from actor_drake.interrupts import StopRequest
from actor_drake.reconstruction.dataset import (
    DEFAULT_CACHE_DIR,
    CloudSet,
    DatasetConfig,
    family_validation_clouds,
    make_batch,
    train_and_validation_clouds,
)
from actor_drake.reconstruction.losses import (
    CHAMFER_ALPHA,
    chamfer_loss,
    random_directions,
    repulsion,
    sliced_wasserstein,
)
from actor_drake.reconstruction.network import ActorNet, NetworkConfig, set_batch_norm_momentum

CHECKPOINT_NAME = "checkpoint.pt"
BEST_NAME = "best.pt"
METRICS_NAME = "metrics.jsonl"


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run; defaults are the paper's values."""

    steps: int = 20_000
    batch_size: int = 8
    learning_rate: float = 1e-4
    #: Steps from which the learning rate is multiplied by another lr_drop_factor (the paper
    #: keeps it constant: none).
    lr_drop_steps: tuple[int, ...] = ()
    lr_drop_factor: float = 0.1
    #: Adam's beta1 (the paper's "momentum 0.9") and beta2.
    adam_betas: tuple[float, float] = (0.9, 0.999)
    #: TensorFlow-style BN decay, scheduled linearly from start to end over bn_decay_steps.
    bn_decay_start: float = 0.5
    bn_decay_end: float = 0.99
    bn_decay_steps: int = 200_000
    loss_alpha: float = CHAMFER_ALPHA
    #: Even coverage (not the paper's; 0 turns a term off): ``loss_alpha`` times this weight
    #: times the sliced 1-Wasserstein distance over ``sliced_wasserstein_directions`` random
    #: directions per step, and times this weight times PU-Net's repulsion (neighbours closer
    #: than ``repulsion_radius`` / sqrt(2), unit-cube units, are pushed apart).
    sliced_wasserstein_weight: float = 0.0
    sliced_wasserstein_directions: int = 32
    repulsion_weight: float = 0.0
    repulsion_radius: float = 0.03
    repulsion_neighbours: int = 8
    #: Weights file (as exported) to start a fresh run from instead of a random
    #: initialisation; a resumed run takes its checkpoint instead.
    init_weights: str | None = None
    #: "auto" (KD-tree on a CPU, cdist on a GPU), "kdtree" or "cdist".
    chamfer_method: str = "auto"
    seed: int = 0
    device: str = "cpu"
    #: Torch intra-op threads per process (1 leaves the other cores to the rest).
    num_threads: int = 1
    #: Batches generated ahead in a background thread (0: inline).
    prefetch_batches: int = 2
    log_every_steps: int = 50
    val_every_steps: int = 500
    checkpoint_every_s: float = 180.0
    #: Training batches averaged into the BN running statistics at export.
    recalibration_batches: int = 200
    #: With a category-conditioned network (``network.category_count``), the share of training
    #: samples shown as of unknown category (code 0), so that one network serves both.
    category_dropout: float = 0.25
    #: The category vectors' learning rate over the rest's: they start at zero and have to
    #: reach the scale of the global feature's spread between inputs, which at the base rate
    #: they had not approached after 4000 steps.
    category_lr_factor: float = 20.0
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def to_dict(self) -> dict:
        values = asdict(self)
        values["network"] = self.network.to_dict()
        return values

    @classmethod
    def from_dict(cls, values: dict) -> "TrainConfig":
        values = dict(values)
        dataset = values.pop("dataset", {}) or {}
        if dataset.get("categories") is not None:
            dataset["categories"] = tuple(dataset["categories"])
        network = NetworkConfig.from_dict(values.pop("network", {}) or {})
        values["adam_betas"] = tuple(values.get("adam_betas", (0.9, 0.999)))
        values["lr_drop_steps"] = tuple(int(s) for s in values.get("lr_drop_steps", ()))
        for name in ("tactile_reach_floor_range_m", "tactile_top_only_floor_range", "anisotropic_scale_range",
                     "tactile_patch_count_range", "tactile_patch_radius_range_m"):
            if name in dataset:
                dataset[name] = tuple(dataset[name])
        known = set(cls.__dataclass_fields__)
        return cls(dataset=DatasetConfig(**dataset), network=network,
                   **{k: v for k, v in values.items() if k in known})


@dataclass
class TrainResult:
    """What :func:`train` returns on every rank (``model`` is this rank's trained network)."""

    step: int
    elapsed_s: float
    best_chamfer_m: float
    val: dict
    rank: int
    world_size: int
    model: torch.nn.Module

    def summary(self) -> dict:
        return {"step": self.step, "elapsed_s": round(self.elapsed_s, 1), "best_val_chamfer_m": self.best_chamfer_m,
                "val": self.val, "world_size": self.world_size}


def category_codes(category_indices: np.ndarray, config: TrainConfig, rng: np.random.Generator):
    """The network's category codes for training samples of the given category indices:
    ``index + 1``, or 0 (unknown) for a ``category_dropout`` share of them; None for an
    unconditioned network (and then ``rng`` is not drawn from)."""
    if not config.network.category_count:
        return None
    codes = np.asarray(category_indices, dtype=np.int64) + 1
    codes[rng.random(len(codes)) < config.category_dropout] = 0
    return codes


def parameter_groups(model: torch.nn.Module, config: TrainConfig) -> list[dict]:
    """The optimiser's parameter groups, each with its ``lr_factor`` over the schedule's rate:
    the category vectors of a conditioned network (``category_lr_factor``) apart from the rest."""
    vectors = [p for name, p in model.named_parameters() if name.startswith("category_embedding.")]
    rest = [p for name, p in model.named_parameters() if not name.startswith("category_embedding.")]
    groups = [{"params": rest, "lr_factor": 1.0}]
    if vectors:
        groups.append({"params": vectors, "lr_factor": config.category_lr_factor})
    return groups


def _as_codes(codes, device: str):
    return None if codes is None else torch.as_tensor(codes, dtype=torch.long, device=device)


def learning_rate_at(step: int, config: TrainConfig) -> float:
    """Learning rate of (0-based) ``step``: ``learning_rate`` times ``lr_drop_factor`` per drop
    step reached. Set on the optimiser every step, so a resumed run follows the schedule of
    its (possibly extended) config rather than the optimiser state's saved rate."""
    drops = sum(step >= s for s in config.lr_drop_steps)
    return config.learning_rate * config.lr_drop_factor ** drops


def training_loss(prediction: torch.Tensor, target: torch.Tensor, config: TrainConfig, step: int) -> dict:
    """The loss of one step and its terms: ``total`` (to minimise), ``chamfer`` (the paper's
    loss, alpha x Chamfer) and, when weighted, ``sliced_wasserstein`` and ``repulsion`` (each
    as added to the total). The sliced directions are drawn from (seed, step), so a resumed
    run draws the same ones."""
    terms = {"chamfer": chamfer_loss(prediction, target, config.loss_alpha, config.chamfer_method)}
    if config.sliced_wasserstein_weight > 0:
        generator = torch.Generator().manual_seed(int(config.seed) * 1_000_003 + int(step))
        directions = random_directions(config.sliced_wasserstein_directions, generator, prediction.device)
        terms["sliced_wasserstein"] = (config.loss_alpha * config.sliced_wasserstein_weight
                                       * sliced_wasserstein(prediction, target, directions).mean())
    if config.repulsion_weight > 0:
        terms["repulsion"] = config.repulsion_weight * repulsion(
            prediction, config.repulsion_radius, config.repulsion_neighbours).mean()
    terms["total"] = sum(terms.values())
    return terms


def bn_momentum_at(step: int, config: TrainConfig) -> float:
    """PyTorch BN momentum (``1 - decay``) at ``step`` of the linear decay schedule."""
    fraction = min(1.0, step / max(1, config.bn_decay_steps))
    decay = config.bn_decay_start + fraction * (config.bn_decay_end - config.bn_decay_start)
    return 1.0 - decay


# -- distributed helpers ----------------------------------------------------------------------

@dataclass(frozen=True)
class _Dist:
    rank: int = 0
    world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def _init_distributed(device: str) -> _Dist:
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size <= 1:
        return _Dist()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.startswith("cuda") else "gloo")
    return _Dist(rank=dist.get_rank(), world_size=dist.get_world_size())


def _broadcast_buffers(model: torch.nn.Module, dist_info: _Dist) -> None:
    """Give every rank rank 0's BN running statistics (DDP's own convention)."""
    if dist_info.world_size > 1:
        import torch.distributed as dist

        for buffer in model.buffers():
            dist.broadcast(buffer, src=0)


def _agree(decision: bool, dist_info: _Dist, device: str = "cpu") -> bool:
    """Rank 0's decision on every rank (a wall-clock decision must be collective)."""
    if dist_info.world_size <= 1:
        return decision
    import torch.distributed as dist

    flag = torch.tensor([int(decision)], device=device)
    dist.broadcast(flag, src=0)
    return bool(flag.item())


# -- data ---------------------------------------------------------------------------------------

class _BatchStream:
    """Batches for one rank, generated ahead in a thread; batch ``k`` uses seed (seed, rank, k)."""

    def __init__(self, clouds: CloudSet, config: TrainConfig, dist_info: _Dist, first_step: int):
        self._clouds = clouds
        self._config = config
        self._shard = np.arange(dist_info.rank, len(clouds), dist_info.world_size)
        self._rank = dist_info.rank
        self._step = first_step
        self._queue: queue.Queue | None = None
        if config.prefetch_batches > 0:
            self._queue = queue.Queue(maxsize=config.prefetch_batches)
            self._stop = threading.Event()
            self._thread = threading.Thread(target=self._produce, args=(first_step,), daemon=True)
            self._thread.start()

    def _make(self, step: int):
        rng = np.random.default_rng([self._config.seed, self._rank, step])
        indices = rng.choice(self._shard, size=self._config.batch_size, replace=True)
        inputs, targets, extents = make_batch(self._clouds, indices, self._config.dataset, rng)
        return inputs, targets, extents, category_codes(self._clouds.category[indices], self._config, rng)

    def _produce(self, step: int) -> None:
        while not self._stop.is_set():
            batch = self._make(step)
            while not self._stop.is_set():
                try:
                    self._queue.put(batch, timeout=0.5)
                    break
                except queue.Full:
                    continue
            step += 1

    def next(self):
        if self._queue is None:
            batch = self._make(self._step)
        else:
            batch = self._queue.get()
        self._step += 1
        return batch

    def close(self) -> None:
        if self._queue is not None:
            self._stop.set()
            self._thread.join(timeout=5)


def validation_batches(clouds: CloudSet, config: DatasetConfig, n_points: int = 100, seed: int = 12345):
    """A fixed validation set: every instance once as a tactile-like and once as a uniform
    voxel input of ``n_points``; returns ``(inputs, targets, extents_m, category, tactile)``."""
    rng = np.random.default_rng(seed)
    indices = np.repeat(np.arange(len(clouds)), 2)
    tactile = np.tile([True, False], len(clouds))
    inputs, targets, extents = make_batch(clouds, indices, config, rng, n=n_points, tactile=tactile)
    return inputs, targets, extents, clouds.category[indices], tactile


@torch.no_grad()
def validate(model: torch.nn.Module, val, categories, device: str, chunk: int = 32) -> dict:
    """Mean Chamfer distance in metres per category (and overall, and tactile-only) on a
    fixed validation set from :func:`validation_batches` (a category-conditioned network is
    told each input's category)."""
    from actor_drake.reconstruction.losses import chamfer_kdtree

    inputs, targets, extents, category, tactile = val
    was_training = model.training
    model.eval()
    values = []
    for start in range(0, len(inputs), chunk):
        x = torch.as_tensor(inputs[start:start + chunk], device=device)
        y = torch.as_tensor(targets[start:start + chunk], device=device)
        codes = category[start:start + chunk] + 1 if model.config.category_count else None
        values.append(chamfer_kdtree(model(x, _as_codes(codes, device)), y).cpu().numpy())
    model.train(was_training)
    chamfer_m = np.concatenate(values) * extents
    result = {"chamfer_m": {name: float(chamfer_m[category == i].mean()) for i, name in enumerate(categories)
                            if np.any(category == i)}}
    result["chamfer_m_mean"] = float(chamfer_m.mean())
    result["chamfer_m_tactile"] = float(chamfer_m[tactile].mean())
    return result


# -- checkpoints --------------------------------------------------------------------------------

#: What a resumable checkpoint holds.
CHECKPOINT_KEYS = ("model", "optimiser", "step", "elapsed_s", "torch_rng", "config")


def _save_atomic(payload: dict, path: Path) -> None:
    """Save through a temporary file renamed over ``path``: a process killed while saving
    leaves the previous file intact (and a stale temporary, removed on the next start)."""
    with atomic_path(path) as temporary:
        torch.save(payload, temporary)


def load_checkpoint(path, device: str = "cpu") -> dict | None:
    """The training state saved in ``path``; None, with an InputWarning, when there is no
    checkpoint to resume. A truncated or foreign file is a CheckpointError."""
    path = Path(path)
    if not path.exists():
        warnings.warn(f"no checkpoint {path} to resume from; training starts at step 0", InputWarning, stacklevel=2)
        return None
    if path.is_dir():
        raise CheckpointError(f"cannot resume: {path} is a folder, not a checkpoint file")
    try:
        state = torch.load(path, map_location=device, weights_only=False)
    except Exception as error:  # torch raises many types for truncated or garbage files
        message = str(error).splitlines()[0] if str(error) else ""
        raise CheckpointError(f"cannot resume from {path}: not a readable checkpoint "
                              f"({type(error).__name__}{': ' + message if message else ''})") from None
    missing = [key for key in CHECKPOINT_KEYS if not isinstance(state, dict) or key not in state]
    if missing:
        raise CheckpointError(f"cannot resume from {path}: not a training checkpoint (missing {', '.join(missing)})")
    return state


def _log(path: Path, record: dict) -> None:
    with open(path, "a") as stream:
        stream.write(json.dumps(record) + "\n")


def train(config: TrainConfig, out_dir, resume: bool = False, factory=None,
          cache_dir: Path | None = DEFAULT_CACHE_DIR, progress: bool = True, family_factory=None) -> "TrainResult":
    """Train (or resume training) into ``out_dir``: ``checkpoint.pt`` (latest, resumable),
    ``best.pt`` (best validation Chamfer on the instance split), ``metrics.jsonl`` (one JSON
    record per log or validation event; validation also on the held-out generator families
    when the dataset config asks for them, made by ``family_factory``, default the objects'
    held-out families). Returns a :class:`TrainResult`."""
    out_dir = Path(out_dir)
    dist_info = _init_distributed(config.device)
    torch.set_num_threads(config.num_threads)
    torch.manual_seed(config.seed + dist_info.rank)
    device = config.device
    if dist_info.world_size > 1 and device.startswith("cuda"):
        device = f"cuda:{int(os.environ.get('LOCAL_RANK', dist_info.rank))}"
        torch.cuda.set_device(device)

    checkpoint_path = out_dir / CHECKPOINT_NAME
    # The checkpoint is read before the dataset is built: a bad one fails in a second.
    state = load_checkpoint(checkpoint_path, device) if resume else None
    if state is not None and NetworkConfig.from_dict(state["config"]["network"]) != config.network:
        raise ConfigError(f"{checkpoint_path} was trained with a different network config")
    if dist_info.is_main:
        make_dir(out_dir)
        for stale in stale_temporaries(checkpoint_path) + stale_temporaries(out_dir / BEST_NAME):
            stale.unlink(missing_ok=True)  # a save interrupted by a kill; the file itself is intact

    train_clouds, val_clouds = train_and_validation_clouds(config.dataset, factory, cache_dir,
                                                           progress=progress and dist_info.is_main)
    categories = train_clouds.categories
    val = validation_batches(val_clouds, config.dataset) if dist_info.is_main else None
    family_clouds = (family_validation_clouds(config.dataset, family_factory, cache_dir, progress=progress)
                     if dist_info.is_main else None)
    val_family = validation_batches(family_clouds, config.dataset) if family_clouds is not None else None

    model = ActorNet(config.network).to(device)
    optimiser = torch.optim.Adam(parameter_groups(model, config), lr=config.learning_rate, betas=config.adam_betas)
    step, elapsed_s, best = 0, 0.0, float("inf")
    if state is not None:
        try:
            model.load_state_dict(state["model"])
            optimiser.load_state_dict(state["optimiser"])
        except (RuntimeError, ValueError, KeyError) as error:
            raise CheckpointError(f"cannot resume from {checkpoint_path}: its weights do not fit this network "
                                  f"({str(error).splitlines()[0]})") from None
        step, elapsed_s, best = state["step"], state["elapsed_s"], state.get("best_chamfer_m", best)
        torch.set_rng_state(state["torch_rng"])
    elif config.init_weights:
        from actor_drake.reconstruction.inference import load_model

        initial = load_model(config.init_weights)
        # An unconditioned file may start a conditioned run: its category vectors start at zero.
        widened = (not initial.net.config.category_count and
                   replace(initial.net.config, category_count=config.network.category_count) == config.network)
        if initial.net.config != config.network and not widened:
            raise ConfigError(f"{config.init_weights} has a different network config")
        model.load_state_dict(initial.net.state_dict(), strict=not widened)
    if dist_info.is_main:
        write_text(out_dir / "config.json", json.dumps(config.to_dict(), indent=2))

    net = model
    if dist_info.world_size > 1:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(model, device_ids=[device] if device.startswith("cuda") else None)

    metrics_path = out_dir / METRICS_NAME

    def checkpoint() -> None:
        _broadcast_buffers(model, dist_info)
        if dist_info.is_main:
            _save_atomic({"model": model.state_dict(), "optimiser": optimiser.state_dict(), "step": step,
                          "elapsed_s": elapsed_s, "best_chamfer_m": best, "torch_rng": torch.get_rng_state(),
                          "config": config.to_dict(), "categories": list(categories)}, checkpoint_path)

    stream = _BatchStream(train_clouds, config, dist_info, step)
    bar = None
    if progress and dist_info.is_main:
        from tqdm import tqdm

        bar = tqdm(total=config.steps, initial=step, desc="training", unit="step", dynamic_ncols=True)
    model.train()
    started = time.perf_counter() - elapsed_s
    last_checkpoint = time.perf_counter()
    running, running_n, running_terms = 0.0, 0, {}
    last_val: dict = {}
    try:
        with StopRequest() as stop:
            while step < config.steps:
                inputs, targets, _, codes = stream.next()
                set_batch_norm_momentum(model, bn_momentum_at(step, config))
                for group in optimiser.param_groups:
                    # No lr_factor in older checkpoints.
                    group["lr"] = learning_rate_at(step, config) * group.get("lr_factor", 1.0)
                x = torch.as_tensor(inputs, device=device)
                y = torch.as_tensor(targets, device=device)
                terms = training_loss(net(x, _as_codes(codes, device)), y, config, step)
                optimiser.zero_grad(set_to_none=True)
                terms["total"].backward()
                optimiser.step()
                step += 1
                elapsed_s = time.perf_counter() - started
                running += float(terms["total"].detach())
                for name, value in terms.items():
                    if name != "total":
                        running_terms[name] = running_terms.get(name, 0.0) + float(value.detach())
                running_n += 1
                if bar is not None:
                    bar.update(1)
                if dist_info.is_main and (step % config.log_every_steps == 0 or step == config.steps):
                    record = {"kind": "train", "step": step, "time_s": round(elapsed_s, 2), "loss": running / running_n,
                              "bn_momentum": bn_momentum_at(step, config), "lr": learning_rate_at(step - 1, config)}
                    if len(running_terms) > 1:
                        record["terms"] = {name: value / running_n for name, value in running_terms.items()}
                    _log(metrics_path, record)
                    if bar is not None:
                        bar.set_postfix(loss=f"{record['loss']:.3f}", val_cd_mm=f"{best * 1e3:.2f}")
                    running, running_n, running_terms = 0.0, 0, {}
                if step % config.val_every_steps == 0 or step == config.steps:
                    _broadcast_buffers(model, dist_info)
                    if dist_info.is_main:
                        last_val = validate(model, val, categories, device)
                        if val_family is not None:
                            last_val["held_out_families"] = validate(model, val_family, categories, device)
                        _log(metrics_path, {"kind": "val", "step": step, "time_s": round(elapsed_s, 2), **last_val})
                        if last_val["chamfer_m_mean"] < best:
                            best = last_val["chamfer_m_mean"]
                            _save_atomic({"model": model.state_dict(), "step": step, "config": config.to_dict(),
                                          "categories": list(categories), "val": last_val}, out_dir / BEST_NAME)
                if step % config.log_every_steps == 0 and _agree(
                        time.perf_counter() - last_checkpoint > config.checkpoint_every_s, dist_info, device):
                    checkpoint()
                    last_checkpoint = time.perf_counter()
                # Interrupted (Ctrl-C, kill): keep this finished step. Several processes stop together, at a log step.
                if (stop.requested if dist_info.world_size <= 1 else
                        step % config.log_every_steps == 0 and _agree(stop.requested, dist_info, device)):
                    checkpoint()
                    raise KeyboardInterrupt
            checkpoint()
    finally:
        stream.close()
        if bar is not None:
            bar.close()
    return TrainResult(step=step, elapsed_s=elapsed_s, best_chamfer_m=best, val=last_val, rank=dist_info.rank,
                       world_size=dist_info.world_size, model=model)


# -- export -------------------------------------------------------------------------------------

@torch.no_grad()
def recalibrate_batch_norm(model: torch.nn.Module, clouds: CloudSet, config: TrainConfig, n_batches: int,
                           seed: int = 2024) -> None:
    """Replace the BN running statistics by their exact average over ``n_batches`` training
    batches (train-mode forward passes without gradients); learned weights are untouched."""
    for module in model.modules():
        if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
            module.reset_running_stats()
    set_batch_norm_momentum(model, None)
    model.train()
    device = next(model.parameters()).device
    rng = np.random.default_rng(seed)
    for _ in range(n_batches):
        indices = rng.choice(len(clouds), size=config.batch_size)
        inputs, _, _ = make_batch(clouds, indices, config.dataset, rng)
        codes = category_codes(clouds.category[indices], config, rng)
        model(torch.as_tensor(inputs, device=device), _as_codes(codes, device))
    model.eval()


def export_weights(checkpoint_path, out_path, factory=None, cache_dir: Path | None = DEFAULT_CACHE_DIR,
                   recalibrate: bool = True, metadata: dict | None = None) -> dict:
    """Write the shipped weights file: an fp16 state dict, the network config, the training
    categories and ``metadata`` (to which the training wall time ``train_elapsed_s``, the
    number of ``recalibration_batches`` used, 0 for none, and the torch version are added).
    BN statistics are recalibrated on training data first."""
    state = load_checkpoint(checkpoint_path)
    if state is None:
        raise CheckpointError(f"no checkpoint {checkpoint_path} to export")
    config = TrainConfig.from_dict(state["config"])
    model = ActorNet(config.network)
    model.load_state_dict(state["model"])
    recalibration_batches = config.recalibration_batches if recalibrate else 0
    if recalibration_batches > 0:
        train_clouds, _ = train_and_validation_clouds(config.dataset, factory, cache_dir)
        recalibrate_batch_norm(model, train_clouds, config, recalibration_batches)
    recorded = {"train_elapsed_s": state.get("elapsed_s"), "recalibration_batches": recalibration_batches,
                "torch": torch.__version__}
    return save_weights(model, out_path, categories=state.get("categories"), step=state["step"],
                        train_config=config, metadata={**recorded, **(metadata or {})})


def save_weights(model: ActorNet, out_path, categories=None, step: int | None = None,
                 train_config: TrainConfig | None = None, metadata: dict | None = None) -> dict:
    """Write ``model`` as a weights file that :func:`~actor_drake.reconstruction.inference.load_model`
    reads: fp16 state dict, network config, training categories, step, config, metadata."""
    half = {k: (v.half() if v.is_floating_point() else v) for k, v in model.state_dict().items()}
    payload = {"format": "actor-drake-reconstruction/1", "state_dict": half, "network": model.config.to_dict(),
               "categories": list(categories) if categories else None, "step": step,
               "train_config": train_config.to_dict() if train_config else None, "metadata": metadata or {}}
    _save_atomic(payload, Path(out_path))
    return payload


__all__ = ["TrainConfig", "TrainResult", "bn_momentum_at", "export_weights", "learning_rate_at", "load_checkpoint",
           "recalibrate_batch_norm", "training_loss",
           "save_weights", "train", "validate", "validation_batches"]
