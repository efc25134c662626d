"""The training loop (notebook 03): seeded batches of augmented crops, one optimiser step each.

:func:`fit` runs the epochs; :func:`agn_lite.training.train.train` wraps it in a run folder
(checkpoints, resume, the command line). ``config`` is a :class:`agn_lite.training.train.TrainConfig`.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.distributed as dist
from tqdm.auto import tqdm

from .data import GraspDataset
from .evaluate import evaluate_model
from .loss import attention_loss, grasp_loss
from .metrics import STANDARD_KEY


def fit(
    model, optimiser, dataset, val_set, config, device="cpu", start_epoch=0, rank=0, world=1, progress=True, save=None
):
    """The training loop: epochs of freshly augmented batches, one optimiser step each.

    After each epoch the first process scores ``val_set`` and passes the epoch's record
    to ``save`` (:func:`train` writes the run's checkpoints there). Under ``torchrun``
    (``world`` > 1) the model is wrapped in DistributedDataParallel. Notebook 03.
    """
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    schedule = lr_schedule(optimiser, config, start_epoch * config.batches_per_epoch)
    for epoch in range(start_epoch, config.epochs):
        net.train()
        batches = tqdm(
            epoch_loader(dataset, config, epoch, rank, world),
            desc=f"epoch {epoch + 1}/{config.epochs}",
            leave=False,
            disable=not (progress and rank == 0),
        )
        losses = []
        for inputs, targets, _ in batches:
            losses.append(training_step(net, optimiser, inputs.to(device), targets.to(device), config))
            schedule.step()
            batches.set_postfix(loss=f"{np.mean(losses):.4f}")
        if world > 1:
            _average_buffers(model, world)  # DDP syncs the gradients, not BatchNorm's running statistics
        if rank == 0:
            result = evaluate_model(model, val_set)
            record = {
                "epoch": epoch + 1,
                "train_loss": float(np.mean(losses)),
                "val_loss": result["loss"],
                "val_accuracy": result["accuracy"][STANDARD_KEY],
                "val_iou": result["mean_iou"],
            }
            if save is not None:
                save(record)
    # (the DDP wrapper, which holds the process group, is freed on return: before train() destroys the group)


def training_step(net, optimiser, inputs: torch.Tensor, targets: torch.Tensor, config) -> float:
    """One optimisation step on one batch; returns the loss.

    The loss compares the maps before the network's last (parameter-free) upsampling
    with targets on that grid (the dataset draws them there: ``target_stride``).
    """
    inputs = inputs.contiguous(memory_format=torch.channels_last)  # measured faster for thin convs on a CPU
    output, alphas = net(inputs, return_attention=True, upsample=False)
    loss = grasp_loss(output, targets, config.positive_weight)
    if config.attention_loss:
        loss = loss + config.attention_loss * attention_loss(alphas, targets[:, :1], inputs.shape[-1])
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    optimiser.step()
    return loss.item()


def epoch_loader(dataset: GraspDataset, config, epoch: int, rank: int = 0, world: int = 1):
    """The batches of one epoch: ``batches_per_epoch`` batches of freshly augmented crops."""
    dataset.reseed([config.seed, epoch, rank, 1])  # augmentation seeded per epoch: a resumed run repeats its crops
    return torch.utils.data.DataLoader(
        torch.utils.data.Subset(dataset, epoch_indices(len(dataset), config, epoch, rank, world)),
        batch_size=config.batch_size,
        num_workers=0,
        collate_fn=GraspDataset.collate,
    )


def epoch_indices(n_samples: int, config, epoch: int, rank: int = 0, world: int = 1) -> list[int]:
    """The sample indices of one epoch for one process: seeded by (seed, epoch), sharded by rank.

    This is the distributed sampler: every process computes the same global list and
    takes every ``world``-th entry, so ranks never overlap and a resumed run draws
    exactly what the uninterrupted run would have.
    """
    rng = np.random.default_rng([config.seed, epoch])
    total = config.batches_per_epoch * config.batch_size * world
    return rng.integers(0, n_samples, size=total)[rank::world].tolist()


def lr_schedule(optimiser, config, start_step: int = 0) -> torch.optim.lr_scheduler.LambdaLR:
    """torch's ``LambdaLR`` for the run's schedule, at ``start_step``.

    ``constant``; ``cosine``, a cosine decay to 0 over the run; ``warmup-cosine``, the
    same after a linear rise from 0 over the first ``config.warmup`` of the steps (a high
    peak rate is safe only once Adam's moment estimates have settled). Set from the step
    number, so a resumed run continues the schedule exactly.
    """
    total = config.epochs * config.batches_per_epoch
    warmup = round(config.warmup * total) if config.schedule == "warmup-cosine" else 0

    def factor(step):
        if config.schedule == "constant":
            return 1.0
        if step < warmup:
            return (step + 1) / warmup
        return 0.5 * (1 + math.cos(math.pi * min((step - warmup) / (total - warmup), 1.0)))

    for group in optimiser.param_groups:
        group.setdefault("initial_lr", config.lr)
    return torch.optim.lr_scheduler.LambdaLR(optimiser, factor, last_epoch=start_step - 1)


def _average_buffers(model: torch.nn.Module, world: int) -> None:
    """Average BatchNorm running statistics over the processes (DDP syncs gradients, not these)."""
    for buffer in model.buffers():
        if buffer.is_floating_point():
            dist.all_reduce(buffer)
            buffer /= world
        else:
            dist.broadcast(buffer, 0)
