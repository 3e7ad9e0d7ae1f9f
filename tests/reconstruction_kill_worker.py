"""Run by test_reconstruction_train.py in a subprocess: train with the config in argv[1]
into argv[2] and SIGKILL this process halfway through writing its second checkpoint, as an
out-of-memory kill or a power cut would."""

import json
import os
import signal
import sys
from pathlib import Path

import torch

from actor_drake.reconstruction.dataset import primitive_factory
from actor_drake.reconstruction.train import TrainConfig, train

config = TrainConfig.from_dict(json.loads(Path(sys.argv[1]).read_text()))
out = Path(sys.argv[2])
save = torch.save
checkpoints = 0


def save_then_die(payload, path, *args, **kwargs):
    global checkpoints
    if "optimiser" in payload:
        checkpoints += 1
        if checkpoints == 2:
            save(payload, path, *args, **kwargs)
            data = Path(path).read_bytes()
            Path(path).write_bytes(data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
    save(payload, path, *args, **kwargs)


torch.save = save_then_die
train(config, out / "run", factory=primitive_factory, cache_dir=out / "cache", progress=False)
