"""How the even-coverage term was chosen: the same short fine-tune of a weights file (the
16000-step parametric-generator weights by default) on the generator families, once per
loss, then Chamfer and EMD on the instance and held-out family validation sets.

    .venv/bin/python -m benchmarks.tune_coverage_loss [--steps 400] [--weights PATH]

Not part of ``python -m benchmarks`` (a one-off study: about 10 minutes per loss at one
thread on a busy 2-core machine). EMD here is the block-exact approximation
(``metrics.emd_approx``, an upper bound within about 10 % of the exact one); every variant
is measured on the same inputs. Runs go to ``runs/tune_coverage_<loss>`` (ignored).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

#: The losses compared: extra TrainConfig fields on top of the paper's Chamfer.
VARIANTS = {"chamfer": {}, "chamfer+sliced-W": {"sliced_wasserstein_weight": 1.0},
            "chamfer+sliced-W+repulsion": {"sliced_wasserstein_weight": 1.0, "repulsion_weight": 1.0}}


def measure(model, sets) -> dict:
    import torch

    from actor_drake.metrics import chamfer, emd_approx

    row = {}
    for label, (x, y, extents, _, _) in sets.items():
        with torch.no_grad():
            prediction = model.eval()(torch.as_tensor(x)).numpy()
        row[label] = {"chamfer_mm": 1e3 * float(np.mean([chamfer(p, t) * e for p, t, e in zip(prediction, y, extents)])),
                      "emd_mm": 1e3 * float(np.mean([emd_approx(p, t) * e for p, t, e in zip(prediction, y, extents)]))}
    return row


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--weights", default="runs/actor_net/phase2.pt")
    parser.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), default=tuple(VARIANTS))
    args = parser.parse_args(argv)

    from actor_drake.reconstruction.dataset import DatasetConfig, family_validation_clouds, train_and_validation_clouds
    from actor_drake.reconstruction.inference import load_model
    from actor_drake.reconstruction.train import TrainConfig, train, validation_batches

    data = DatasetConfig(train_instances_per_category=400, family_val_instances_per_category=8,
                         anisotropic_scale_range=(0.85, 1.15), max_tilt_rad=0.05)
    base = TrainConfig(steps=args.steps, learning_rate=1e-4, bn_decay_start=0.99, bn_decay_steps=1,
                       val_every_steps=10 ** 9, checkpoint_every_s=1e9, init_weights=args.weights, dataset=data)
    _, val = train_and_validation_clouds(data)
    sets = {"instances": validation_batches(val, data),
            "held-out families": validation_batches(family_validation_clouds(data), data)}
    results = {"start": measure(load_model(args.weights).net, sets)}
    print("start", json.dumps(results["start"]), flush=True)
    for name in args.variants:
        start = time.perf_counter()
        model = train(replace(base, **VARIANTS[name]), f"runs/tune_coverage_{name}", progress=False).model
        results[name] = {**measure(model, sets), "minutes": (time.perf_counter() - start) / 60}
        print(name, json.dumps(results[name]), flush=True)
    print(f"\n{'loss':<28}" + "".join(f"{s + ' ' + m:>26}" for s in sets for m in ("CD mm", "EMD mm")))
    for name, row in results.items():
        print(f"{name:<28}" + "".join(f"{row[s][k]:>26.2f}" for s in sets for k in ("chamfer_mm", "emd_mm")))
    return results


if __name__ == "__main__":
    main()
