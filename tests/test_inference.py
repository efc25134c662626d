"""From a network's output to grasps: the full-image detector and the evaluation loop."""

import math

import cv2
import numpy as np
import pytest
import torch

from agn_lite.checkpoint import load_model, pretrained_path
from agn_lite.cornell import find_cornell_samples, load_images
from agn_lite.data import GraspDataset
from agn_lite.evaluate import evaluate_model
from agn_lite.grasp import Grasp, GraspRectangle
from agn_lite.images import shrink_for_network
from agn_lite.inference import GraspDetector
from agn_lite.maps import WIDTH_SCALE
from agn_lite.metrics import is_correct
from agn_lite.models import build_model

from .samples import write_sample


class FixedGrasp(torch.nn.Module):
    """A stand-in network: one grasp of the given angle and width at the centre of every input."""

    def __init__(self, angle: float, width: float):
        super().__init__()
        self.angle, self.width = angle, width
        self.unused = torch.nn.Parameter(torch.zeros(1))  # the evaluation reads the device from a parameter

    def forward(self, x):
        n, _, h, w = x.shape
        yy, xx = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        q = torch.exp(-((yy - (h - 1) / 2) ** 2 + (xx - (w - 1) / 2) ** 2) / 50.0)
        maps = torch.stack(
            [
                q,
                torch.full_like(q, math.cos(2 * self.angle)),
                torch.full_like(q, math.sin(2 * self.angle)),
                torch.full_like(q, self.width / WIDTH_SCALE),
            ]
        )
        return maps.expand(n, -1, -1, -1)


@pytest.mark.parametrize("size", [(101, 77), (224, 224), (75, 130)])
def test_detector_crops_the_padded_output_back(size):
    # The detector pads to a multiple of the stride (16); its maps must be the image's size again.
    rgb = np.random.default_rng(0).integers(0, 256, (*size, 3), dtype=np.uint8)
    detector = GraspDetector(build_model("agn", "rgb"))
    assert detector.maps(rgb).shape == (4, *size)
    for grasp in detector(rgb, n=3):
        assert 0 <= grasp.x < size[1] and 0 <= grasp.y < size[0]


def test_evaluation_applies_the_angle_tolerance(tmp_path):
    # The truth is horizontal, the prediction turned by 35 degrees at the same centre: it passes
    # the rectangle metric with a 40-degree tolerance and fails with the standard 30.
    write_sample(tmp_path, "0100", [Grasp(320, 240, 0.0, 40, 20)])
    dataset = GraspDataset(find_cornell_samples(tmp_path))
    model = FixedGrasp(math.radians(35), 40)
    _, _, corners = dataset[0]
    prediction = [Grasp(111.5, 111.5, math.radians(35), 40, 20)]
    truth = [Grasp(111.5, 111.5, 0.0, 40, 20).to_rectangle()]
    for tolerance, expected in ((30, False), (40, True)):
        assert is_correct(prediction, truth, 0.25, tolerance) is expected  # the independent check
        result = evaluate_model(model, dataset, jaccards=(0.25,), angle_tol_deg=tolerance)
        assert result["accuracy"]["0.25"] == float(expected) and result["angle_tol_deg"] == tolerance


def test_a_whole_image_is_shrunk_as_predict_shrinks_it_with_the_labels_moved_along(tmp_path):
    # 1280 x 960 is twice the networks' scale: the image is halved, and so is every label,
    # which must still cover the white rectangle painted where it was.
    write_sample(tmp_path, "0100", [Grasp(640, 480, 0.3, 120, 40)], size=(960, 1280))
    inputs, targets, corners = GraspDataset(find_cornell_samples(tmp_path), crop="full")[0]
    assert inputs.shape == (3, 480, 640) and targets.shape == (4, 480, 640)
    label = GraspRectangle(corners[0].numpy())
    assert np.allclose(label.center, (319.75, 239.75)) and label.to_grasp().width == pytest.approx(60, abs=0.01)
    inside = np.zeros((480, 640), np.uint8)
    cv2.fillPoly(inside, [np.round(label.corners).astype(np.int32)], 1)
    assert inputs[0].numpy()[inside == 1].mean() > inputs[0].numpy()[inside == 0].mean() + 0.5


def test_the_full_image_score_uses_the_grasp_that_predict_finds(tmp_path):
    # 1100 x 750 is shrunk to 640 x 436, and 436 is no multiple of the AGN's stride: the
    # evaluation must shrink, pad and fold as GraspDetector does to find its grasp.
    write_sample(tmp_path, "0100", [Grasp(500, 400, 0.5, 80, 30)], size=(750, 1100), depth=False)
    model, _ = load_model(pretrained_path("agn", "rgb"))
    result = evaluate_model(model, GraspDataset(find_cornell_samples(tmp_path), crop="full"))
    rgb, _ = load_images(tmp_path / "pcd0100r.png")
    (grasp,) = GraspDetector(model)(shrink_for_network(rgb))
    assert result["images"][0]["grasp"] == [
        round(v, 2) for v in (grasp.x, grasp.y, grasp.angle, grasp.width, grasp.length)
    ]


def test_the_full_image_score_of_a_real_photo_is_predicts_grasp(cornell_dir):
    # The same on a real 640 x 480 photo and a trained network: one pipeline for both.
    (sample,) = [s for s in find_cornell_samples(cornell_dir) if s.id == "0100"]
    checkpoint = pretrained_path("agn_real", "rgb")
    model, _ = load_model(checkpoint)
    result = evaluate_model(model, GraspDataset([sample], crop="full"))
    (grasp,) = GraspDetector.from_checkpoint(checkpoint)(load_images(sample.rgb)[0])
    assert result["images"][0]["grasp"] == [
        round(v, 2) for v in (grasp.x, grasp.y, grasp.angle, grasp.width, grasp.length)
    ]
