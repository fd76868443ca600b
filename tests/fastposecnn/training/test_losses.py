"""Losses: SymQuaternion invariance, matching by mask IoU, zero loss on oracle outputs."""

import math

import numpy as np
import torch

from nocs import pose
from fastposecnn.training import losses, matching, rotation_loss
from fastposecnn.data import NocsViews, collate
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.inference.oracle import oracle_outputs


def _quat(R):
    return torch.tensor(pose.quaternion_from_matrix(R), dtype=torch.float32)


def test_quaternion_multiply_matches_matrix_product():
    A, B = pose.rotation_x(0.3) @ pose.rotation_z(1.1), pose.rotation_y(-0.7) @ pose.rotation_x(2.0)
    q = rotation_loss.quaternion_multiply(torch.tensor(pose.quaternion_from_matrix(A)),
                                   torch.tensor(pose.quaternion_from_matrix(B)))
    np.testing.assert_allclose(pose.matrix_from_quaternion(q.numpy()), A @ B, atol=1e-10)


def test_sym_quaternion_invariant_about_y_for_symmetric_only():
    R_gt = pose.rotation_x(0.5) @ pose.rotation_z(-0.4) @ pose.rotation_y(0.2)
    R_gt_t = torch.tensor(R_gt, dtype=torch.float32)[None]
    for phi_deg in (0, 37, 90, 181, 300):
        # the same object turned about its own y axis: right-multiplied for object->camera
        q = _quat(R_gt @ pose.rotation_y(math.radians(phi_deg)))[None]
        sym = rotation_loss.sym_quaternion_loss(q, R_gt_t, torch.tensor([0]))
        plain = rotation_loss.sym_quaternion_loss(q, R_gt_t, torch.tensor([1]))
        assert float(sym) < 1e-4
        assert (float(plain) > 0.5) == (phi_deg not in (0,))
    # a left-multiplied rotation (about the camera's y) is not a symmetry of the object
    q_left = _quat(pose.rotation_y(math.radians(60)) @ R_gt)[None]
    assert float(rotation_loss.sym_quaternion_loss(q_left, R_gt_t, torch.tensor([0]))) > 0.3


def test_sym_quaternion_n_fold_and_sign_invariance():
    R_gt = torch.tensor(pose.rotation_x(0.3), dtype=torch.float32)[None]
    q90 = _quat(pose.rotation_x(0.3) @ pose.rotation_y(math.pi / 2))[None]
    q45 = _quat(pose.rotation_x(0.3) @ pose.rotation_y(math.pi / 4))[None]
    assert float(rotation_loss.sym_quaternion_loss(q90, R_gt, torch.tensor([4]))) < 1e-4
    assert float(rotation_loss.sym_quaternion_loss(q45, R_gt, torch.tensor([4]))) > 0.5
    assert float(rotation_loss.sym_quaternion_loss(-_quat(pose.rotation_x(0.3))[None], R_gt, torch.tensor([1]))) < 1e-5


def test_match_instances_takes_highest_iou():
    inst = torch.zeros(10, 10, dtype=torch.long)
    inst[0:5, 0:5] = 1
    inst[6:10, 6:10] = 2
    pred = torch.zeros(10, 10, dtype=torch.long)
    pred[0:5, 0:3] = 4       # IoU 15/25 with GT 1
    pred[0:5, 3:6] = 9       # IoU 10/30
    masks, iou = matching.match_instances(pred, inst, 3)
    assert torch.equal(masks[0], pred == 4) and abs(float(iou[0]) - 0.6) < 1e-9
    assert float(iou[1]) == 0 and not masks[1].any()   # nothing overlaps GT 2
    assert float(iou[2]) == 0                          # GT 3 has no pixels


def test_focal_below_cross_entropy_and_zero_when_certain():
    logits = torch.randn(2, 7, 4, 5)
    target = torch.randint(0, 7, (2, 4, 5))
    m = losses.mask_losses(logits, target)
    assert 0 < float(m["mask_focal"]) < float(m["mask_ce"])
    sure = torch.nn.functional.one_hot(target, 7).permute(0, 3, 1, 2).float() * 50
    assert float(losses.mask_losses(sure, target)["mask_ce"]) < 1e-6


def test_oracle_outputs_give_zero_instance_losses(tmp_path):
    write_toy_dataset(tmp_path, 3, np.random.default_rng(4), size=(96, 72))
    ds = NocsViews(tmp_path)
    batch = collate([ds[i] for i in range(3)])
    out = oracle_outputs(batch)
    instance_map = batch["instance_map"]
    loss, terms = losses.FastPoseLoss()(out, batch, "all", pred_labels=instance_map)
    assert terms["matched_fraction"] == 1.0 and terms["num_instances"] >= 3
    for key in ("quaternion", "log_z", "sizes_m", "xy_dense"):
        assert terms[key] < 1e-4, key
    assert terms["xy_voted"] < 1e-2
    noisy = {k: v + 0.3 * torch.randn_like(v) for k, v in out.items()}
    _, worse = losses.FastPoseLoss()(noisy, batch, "all", pred_labels=instance_map)
    assert all(worse[k] > terms[k] for k in ("quaternion", "xy_voted", "log_z", "sizes_m"))


def test_instance_losses_are_differentiable(tmp_path):
    write_toy_dataset(tmp_path, 2, np.random.default_rng(5), size=(64, 48))
    ds = NocsViews(tmp_path)
    batch = collate([ds[0], ds[1]])
    B, H, W = batch["class_map"].shape
    out = {"mask": torch.randn(B, 7, H, W), "quaternion": torch.randn(B, 24, H, W),
           "xy": torch.randn(B, 12, H, W), "log_z": torch.randn(B, 6, H, W), "sizes_m": torch.randn(B, 18, H, W)}
    for v in out.values():
        v.requires_grad_(True)
    loss, _ = losses.FastPoseLoss()(out, batch, "all", pred_labels=batch["instance_map"])
    loss.backward()
    for key, v in out.items():
        assert v.grad is not None and torch.isfinite(v.grad).all() and v.grad.abs().sum() > 0, key
    mask_only, terms = losses.FastPoseLoss()(out, batch, "mask")
    assert set(terms) == {"mask_ce", "mask_focal", "loss"}


def test_stride_form_losses_equal_full_resolution_losses(tmp_path):
    """The losses read the pose fields at full-resolution pixels; the stride form (stride 4,
    bilinear samples) gives the same terms and gradients as upsampling first."""
    write_toy_dataset(tmp_path, 2, np.random.default_rng(6), size=(64, 48))
    ds = NocsViews(tmp_path)
    batch = collate([ds[0], ds[1]])
    B = 2
    torch.manual_seed(0)
    low = {"quaternion": torch.randn(B, 24, 12, 16), "xy": torch.randn(B, 12, 12, 16),
           "log_z": torch.randn(B, 6, 12, 16), "sizes_m": torch.randn(B, 18, 12, 16)}
    for v in low.values():
        v.requires_grad_(True)
    mask = torch.randn(B, 7, 48, 64)
    up = {k: torch.nn.functional.interpolate(v, size=(48, 64), mode="bilinear", align_corners=False)
          for k, v in low.items()}
    loss_fn = losses.FastPoseLoss()
    full, t_full = loss_fn({"mask": mask, **up}, batch, "all", pred_labels=batch["instance_map"])
    grads_full = torch.autograd.grad(full, list(low.values()))
    strided, t_str = loss_fn({"mask": mask, **low, "stride": 4}, batch, "all", pred_labels=batch["instance_map"])
    grads_str = torch.autograd.grad(strided, list(low.values()))
    for k in losses.INSTANCE_TERMS:
        assert math.isclose(t_full[k], t_str[k], rel_tol=1e-4, abs_tol=1e-6), k
    for a, b in zip(grads_full, grads_str):
        assert torch.allclose(a, b, rtol=1e-3, atol=1e-6)
