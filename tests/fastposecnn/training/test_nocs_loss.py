"""The NOCS map loss: the minimum over an instance's symmetry rotations (continuous: a discrete
set, n-fold: its n), so a target turned by such a rotation costs what the original costs; a
class without symmetry is charged for the turn."""

import math

import numpy as np
import torch

from fastposecnn.training.losses import FastPoseLoss
from fastposecnn.training.nocs_loss import nocs_map_loss, rotate_about_y, symmetric_nocs_loss

CONTINUOUS, NONE, TWO_FOLD = 0, 1, 2


def object_points(n, seed=0):
    """(n, 3) NOCS points of an asymmetric cloud (so no turn maps it onto itself)."""
    g = torch.Generator().manual_seed(seed)
    return torch.rand(n, 3, generator=g, dtype=torch.float64) * torch.tensor([0.7, 0.8, 0.3]) + 0.1


def turned(points, angle):
    return rotate_about_y(points, torch.full((len(points), 1), angle, dtype=points.dtype))[:, 0]


def loss_of(pred, target, order, steps=12):
    return float(symmetric_nocs_loss(pred, target, torch.zeros(len(pred), dtype=torch.long),
                                     torch.tensor([order]), steps)[0])


def test_turning_the_target_by_a_symmetry_costs_nothing_for_symmetric_classes():
    pred = object_points(200)
    assert loss_of(pred, pred, NONE) < 1e-12
    for k in range(12):                    # the 12 rotations a continuous symmetry is taken at
        assert loss_of(pred, turned(pred, 2 * math.pi * k / 12), CONTINUOUS) < 1e-12
    assert loss_of(pred, turned(pred, math.pi), TWO_FOLD) < 1e-12
    # between two of the 12 steps the loss is not 0 but below that of the same turn unrolled
    half_step = turned(pred, 2 * math.pi / 24)
    assert 0 < loss_of(pred, half_step, CONTINUOUS) <= loss_of(pred, half_step, NONE)


def test_a_class_without_symmetry_pays_for_the_turn():
    pred = object_points(200)
    for angle in (math.pi / 6, math.pi / 2, math.pi):
        assert loss_of(pred, turned(pred, angle), NONE) > 0.01
    assert loss_of(pred, turned(pred, math.pi / 2), TWO_FOLD) > 0.01   # a quarter turn is no 2-fold symmetry


def test_the_y_axis_is_the_symmetry_axis_and_coordinates_turn_about_the_centre():
    p = torch.tensor([[0.9, 0.2, 0.5]], dtype=torch.float64)
    q = turned(p, math.pi / 2)
    assert torch.allclose(q, torch.tensor([[0.5, 0.2, 0.1]], dtype=torch.float64))


def test_batch_loss_reads_each_instance_in_its_class_block_at_its_pixels():
    """Two instances in one image (a bottle, continuous; a camera, none) and the map loss of
    FastPoseLoss: a prediction equal to the targets turned by a quarter turn costs the bottle
    nothing, the camera its share."""
    H, W, C = 8, 10, 7
    inst_map = torch.zeros(1, H, W, dtype=torch.long)
    inst_map[0, 1:4, 1:5], inst_map[0, 5:8, 4:9] = 1, 2
    target = torch.zeros(1, 3, H, W)
    rng = np.random.default_rng(0)
    target[0, :, inst_map[0] > 0] = torch.tensor(rng.uniform(0.1, 0.9, (3, int((inst_map > 0).sum()))),
                                                 dtype=torch.float32)
    classes = {1: 1, 2: 3}                    # bottle, camera
    pred = torch.full((1, 3 * (C - 1), H, W), 0.5)
    quarter = target.clone()
    pix = inst_map[0] > 0
    quarter[0, :, pix] = turned(target[0, :, pix].t().double(), math.pi / 2).t().float()
    for i, k in classes.items():
        sel = inst_map[0] == i
        pred[0, 3 * (k - 1):3 * k, sel] = quarter[0, :, sel]
    batch = {"instance_map": inst_map, "nocs": target,
             "instances": [{"class_ids": torch.tensor([1, 3]), "symmetry_orders": torch.tensor([CONTINUOUS, NONE])}]}
    loss = float(nocs_map_loss({"nocs": pred}, batch))
    camera_alone = loss_of(pred[0, 6:9, inst_map[0] == 2].t().double(),
                           target[0, :, inst_map[0] == 2].t().double(), NONE)
    assert camera_alone > 0.01 and abs(loss - camera_alone / 2) < 1e-6
    batch["instances"][0]["symmetry_orders"] = torch.tensor([NONE, NONE])
    assert float(nocs_map_loss({"nocs": pred}, batch)) > loss + 0.005


def test_the_mask_stage_leaves_the_nocs_head_out():
    loss = FastPoseLoss()
    assert loss.weights["nocs"] == 1.0 and loss.nocs_symmetry_steps == 12
    terms = loss.terms({"mask": torch.zeros(1, 7, 4, 4), "nocs": torch.zeros(1, 18, 4, 4)},
                       {"class_map": torch.zeros(1, 4, 4, dtype=torch.long), "instances": []}, stage="mask")
    assert sorted(terms) == ["mask_ce", "mask_focal"]
