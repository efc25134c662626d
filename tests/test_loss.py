"""The training losses: the grasp-map loss on a coarser grid, and the kit's attention loss."""

import pytest
import torch
import torch.nn.functional as F

from agn_lite.loss import attention_loss, attention_target, grasp_loss


def test_grasp_loss_is_weighted_mse_summed_over_the_maps():
    torch.manual_seed(0)
    output, targets = torch.randn(2, 4, 8, 8), torch.rand(2, 4, 8, 8)
    targets[:, 0] = (targets[:, 0] > 0.7).float()
    weight = 1 + 9 * (targets[:, :1] > 0).float()
    expected = sum(float((weight * (output[:, c : c + 1] - targets[:, c : c + 1]) ** 2).mean()) for c in range(4))
    assert float(grasp_loss(output, targets, positive_weight=10)) == pytest.approx(expected, rel=1e-6)
    assert float(grasp_loss(output, targets)) == pytest.approx(float(((output - targets) ** 2).mean() * 4), rel=1e-6)


def test_grasp_loss_averages_finer_targets_down_to_the_output():
    torch.manual_seed(1)
    output, targets = torch.randn(1, 4, 4, 6), torch.rand(1, 4, 16, 24)
    assert float(grasp_loss(output, targets)) == pytest.approx(float(grasp_loss(output, F.avg_pool2d(targets, 4))))
    with pytest.raises(ValueError, match="cannot be averaged down"):
        grasp_loss(output, torch.rand(1, 4, 17, 24))


def test_attention_target_dilates_the_grasp_centres_by_the_radius_in_input_pixels():
    quality = torch.zeros(1, 1, 56, 56)  # a target grid 4x coarser than a 224-px input
    quality[0, 0, 28, 28] = 1
    target = attention_target(quality, (56, 56), input_width=224, radius=16)  # 16 px = 4 cells here
    rows = target[0, 0].nonzero()
    assert target.unique().tolist() == [0.0, 1.0]
    assert rows.min(0).values.tolist() == [24, 24] and rows.max(0).values.tolist() == [32, 32]
    coarse = attention_target(quality, (28, 28), input_width=224, radius=16)  # 2 cells on a 28 grid
    rows = coarse[0, 0].nonzero()
    assert rows.min(0).values.tolist() == [12, 12] and rows.max(0).values.tolist() == [16, 16]


def test_attention_loss_prefers_alpha_on_the_grasps():
    quality = torch.zeros(1, 1, 32, 32)
    quality[0, 0, 10:14, 10:14] = 1
    target = attention_target(quality, (32, 32), input_width=128)
    good, bad = 0.05 + 0.9 * target, 0.95 - 0.9 * target
    assert attention_loss({1: good}, quality, 128) < attention_loss({1: torch.full_like(good, 0.5)}, quality, 128)
    assert attention_loss({1: torch.full_like(good, 0.5)}, quality, 128) < attention_loss({1: bad}, quality, 128)
    assert float(attention_loss({}, quality, 128)) == 0.0
