import numpy as np
import pytest
import torch
import torch.nn.functional as F

from nocs import categories
from nocs.cameras import CAMERA, REAL
from nocs.pose import matrix_from_quaternion as np_matrix, project, quaternion_from_matrix, rotation_x, rotation_y
from fastposecnn.postprocess import (aggregate, average_quaternions, break_masks, class_compression, dense_map,
                                     decode, instance_bboxes, matrix_from_quaternion, recover_pose)
from fastposecnn.testing.synthetic_outputs import ellipse_scene, raw_outputs_from_instances

K_OBJ = categories.NUM_CLASSES


def test_quaternion_field_with_sign_flips_averages_to_known_rotation():
    rng = np.random.default_rng(0)
    R = rotation_y(0.7) @ rotation_x(-0.4)
    q = quaternion_from_matrix(R)
    qs = q + rng.normal(0, 0.05, (500, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    qs *= np.where(rng.random(500) < 0.5, -1, 1)[:, None]     # q and -q are the same rotation
    avg = average_quaternions(torch.tensor(qs), torch.zeros(500, dtype=torch.int64), 1)[0].numpy()
    angle = np.degrees(np.arccos(np.clip((np.trace(np_matrix(avg) @ R.T) - 1) / 2, -1, 1)))
    assert angle < 1.0 and avg[0] >= 0


def test_average_quaternions_are_unit_with_w_positive_for_one_pixel_and_for_signed_copies():
    # x dominates both rotations and has the sign opposite to w, so the power iteration (started
    # from the column of the largest diagonal entry, x) ends at -q: the result must be flipped to
    # w >= 0; a one-pixel group (the eigenvalue is 1, no growth) must still come out unit; a group
    # with no pixel gives zeros, not NaN
    q1 = np.array([0.3, -0.9, 0.1, 0.3]) / np.linalg.norm([0.3, -0.9, 0.1, 0.3])
    q2 = np.array([0.2, 0.8, -0.5, -0.1]) / np.linalg.norm([0.2, 0.8, -0.5, -0.1])
    qs = torch.tensor(np.stack([q1, q2, -q2, q2]))
    avg = average_quaternions(qs, torch.tensor([0, 1, 1, 1]), 3).numpy()
    np.testing.assert_allclose(avg, np.stack([q1, q2, np.zeros(4)]), atol=1e-9)


def test_aggregate_equals_per_instance_loop():
    rng = np.random.default_rng(1)
    B, H, W = 2, 24, 30
    cm = np.zeros((B, H, W), np.int64)
    cm[0, 2:10, 3:12], cm[0, 14:20, 5:25], cm[1, 4:20, 4:20] = 1, 3, 6
    cm[1, 22, 27] = 2                                       # a one-pixel instance: its own values
    comp = {"class_map": torch.from_numpy(cm),
            "prob": torch.rand(B, 1, H, W, dtype=torch.float64),
            "quaternion": F.normalize(torch.randn(B, 4, H, W, dtype=torch.float64) + torch.tensor(
                [3.0, 0.5, 0, 0], dtype=torch.float64).view(1, 4, 1, 1), dim=1),
            "xy": F.normalize(torch.randn(B, 2, H, W, dtype=torch.float64), dim=1),
            "log_z": torch.randn(B, 1, H, W, dtype=torch.float64),
            "sizes_m": torch.rand(B, 3, H, W, dtype=torch.float64)}
    pixels = torch.nonzero(comp["class_map"].reshape(-1) > 0).squeeze(1)
    table = {k: v.permute(0, 2, 3, 1).reshape(B * H * W, -1)[pixels] for k, v in comp.items()
             if k != "class_map"}
    table["prob"] = table["prob"][:, 0]
    inst = break_masks(comp["class_map"], 1)
    agg = aggregate({"class_map": comp["class_map"], "pixels": pixels, **table}, inst)
    # instances from elsewhere (no pixel_rows) are located through "pixels": same result
    inst.pixel_rows = None
    agg2 = aggregate({"class_map": comp["class_map"], "pixels": pixels, **table}, inst)
    assert all(torch.allclose(agg[k], agg2[k]) for k in agg)
    for i in range(inst.count):
        b = int(inst.batch_index[i])
        m = (inst.labels[b] == i + 1).numpy()
        assert np.isclose(agg["log_z"][i].item(), comp["log_z"][b, 0].numpy()[m].mean())
        assert np.allclose(agg["sizes_m"][i].numpy(), comp["sizes_m"][b].numpy()[:, m].mean(1))
        assert np.isclose(agg["scores"][i].item(), comp["prob"][b, 0].numpy()[m].mean())
        qs = comp["quaternion"][b].numpy()[:, m].T
        w, v = np.linalg.eigh(qs.T @ qs)
        ref = v[:, -1] * np.sign(v[0, -1])
        assert np.allclose(agg["quaternions"][i].numpy(), ref, atol=1e-6)
        ys, xs = np.nonzero(m)
        assert instance_bboxes(inst)[i].tolist() == [ys.min(), xs.min(), ys.max() + 1, xs.max() + 1]


def test_recover_pose_projects_back_to_the_centroid_with_the_given_intrinsics():
    q = torch.tensor([[1.0, 0, 0, 0], [0.9, 0.1, -0.3, 0.2]], dtype=torch.float64)
    log_z = torch.log(torch.tensor([0.8, 1.5], dtype=torch.float64))
    sizes = torch.tensor([[0.1, 0.2, 0.1], [0.3, 0.05, 0.2]], dtype=torch.float64)
    cent = torch.tensor([[100.0, 50.0], [400.0, 300.0]], dtype=torch.float64)
    K = torch.tensor(np.stack([CAMERA.K, REAL.K]))
    pose = recover_pose(q, log_z, sizes, cent, K, torch.tensor([0, 1]))
    for i, Ki in enumerate((CAMERA.K, REAL.K)):
        t = pose["translations"][i].numpy()
        assert np.isclose(t[2], np.exp(log_z[i].item()))
        assert np.allclose(project(Ki, t[None])[0], cent[i].numpy())
        RT = pose["RTs"][i].numpy()
        s = np.linalg.norm(sizes[i].numpy())
        assert np.isclose(np.cbrt(np.linalg.det(RT[:3, :3])), s)
        assert np.allclose(RT[:3, :3] / s, np_matrix(q[i].numpy()))
        assert np.allclose(pose["extents"][i].numpy() * s, sizes[i].numpy())
        assert np.allclose(RT[3], [0, 0, 0, 1])
    assert np.allclose(matrix_from_quaternion(q).numpy(), np_matrix(q.numpy()))


def test_class_compression_picks_the_argmax_class_channels():
    B, H, W = 1, 4, 5
    out = {"mask": torch.zeros(B, K_OBJ + 1, H, W), "quaternion": torch.randn(B, 4 * K_OBJ, H, W),
           "xy": torch.randn(B, 2 * K_OBJ, H, W), "log_z": torch.randn(B, K_OBJ, H, W),
           "sizes_m": torch.randn(B, 3 * K_OBJ, H, W)}
    out["mask"][0, 0] = 1.0
    out["mask"][0, 4, 1, 2] = 5.0        # pixel (v=1, u=2) is class 4
    comp = class_compression(out)
    assert comp["class_map"][0, 1, 2] == 4 and int((comp["class_map"] > 0).sum()) == 1
    assert comp["pixels"].tolist() == [1 * W + 2]
    q = out["quaternion"][0, 12:16, 1, 2]
    assert torch.allclose(comp["quaternion"][0], q / q.norm())
    v = out["xy"][0, 6:8, 1, 2]
    assert torch.allclose(comp["xy"][0], v / v.norm())
    assert comp["log_z"][0, 0] == out["log_z"][0, 3, 1, 2]
    assert torch.equal(comp["sizes_m"][0], out["sizes_m"][0, 9:12, 1, 2])
    p = torch.softmax(out["mask"][0, :, 1, 2], 0)[4]
    assert torch.isclose(comp["prob"][0], p)
    dense = dense_map(comp, "quaternion")
    assert dense.shape == (1, 4, H, W) and torch.allclose(dense[0, :, 1, 2], q / q.norm())
    assert dense[0, :, 0, 0].abs().sum() == 0          # background stays zero
    out["xy"][0, 6:8, 1, 2] = 0.0                       # a zero vector stays zero, not NaN
    assert torch.equal(class_compression(out)["xy"][0], torch.zeros(2))
    prob = dense_map(comp, "prob")                      # a (N,) table: one channel
    assert prob.shape == (1, 1, H, W) and prob[0, 0, 1, 2] == comp["prob"][0] and prob.sum() == comp["prob"][0]


def test_class_compression_of_a_batch_equals_a_per_pixel_loop_in_float32_and_half():
    # two images of 3 x 7 (H != W, B > 1: image, row and column of a flat index all matter)
    torch.manual_seed(1)
    B, H, W = 2, 3, 7
    widths = {"quaternion": 4, "xy": 2, "log_z": 1, "sizes_m": 3}
    out = {"mask": torch.randn(B, K_OBJ + 1, H, W) * 3}
    out.update({k: torch.randn(B, n * K_OBJ, H, W) for k, n in widths.items()})
    want = class_compression(out)
    fg = [(b, y, x) for b in range(B) for y in range(H) for x in range(W)
          if int(out["mask"][b, :, y, x].argmax()) > 0]
    assert 5 < len(fg) < B * H * W and {b for b, _, _ in fg} == {0, 1}
    assert want["pixels"].tolist() == [b * H * W + y * W + x for b, y, x in fg]
    for i, (b, y, x) in enumerate(fg):
        k = int(out["mask"][b, :, y, x].argmax())
        assert int(want["class_map"][b, y, x]) == k
        assert torch.isclose(want["prob"][i], torch.softmax(out["mask"][b, :, y, x], 0)[k])
        for name, n in widths.items():
            v = out[name][b, n * (k - 1):n * k, y, x]
            v = v / v.norm() if name in ("quaternion", "xy") else v
            assert torch.allclose(want[name][i], v, atol=1e-6), name
    # half-precision outputs (autocast inference) are compressed in float32
    half = class_compression({k: v.half() for k, v in out.items()})
    ref = class_compression({k: v.half().float() for k, v in out.items()})
    for k in ref:
        assert half[k].dtype == ref[k].dtype and torch.equal(half[k], ref[k]), k


def test_stride_form_outputs_give_the_same_maps_as_upsampled_ones():
    torch.manual_seed(0)
    B, h, w, H, W = 2, 8, 10, 30, 40   # low maps cover the padded 32 x 40 image at stride 4
    low = {"quaternion": torch.randn(B, 4 * K_OBJ, h, w) + 2, "xy": torch.randn(B, 2 * K_OBJ, h, w) + 2,
           "log_z": torch.randn(B, K_OBJ, h, w), "sizes_m": torch.randn(B, 3 * K_OBJ, h, w)}
    mask = torch.randn(B, K_OBJ + 1, H, W)
    full = {k: F.interpolate(v, size=(4 * h, 4 * w), mode="bilinear", align_corners=False)[:, :, :H, :W]
            for k, v in low.items()}
    a = class_compression({"mask": mask, **full})
    b = class_compression({"mask": mask, **low, "stride": 4})
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-5), k


def test_decode_recovers_synthetic_instances():
    rng = np.random.default_rng(3)
    maps, cids = [], []
    for _ in range(2):
        m, c = ellipse_scene(120, 160, 4, rng)
        maps.append(m)
        cids.append(c)
    out, truth = raw_outputs_from_instances(np.stack(maps), cids, rng, noise=0.02)
    K = CAMERA.resized(160, 120).K
    dets = decode(out, K, min_area=30)
    checked = 0
    for b, det in enumerate(dets):
        d = det.numpy()
        visible = [j for j in range(4) if np.sum(maps[b] == j + 1) >= 30]
        assert len(det) >= len(visible) - 1          # a blob may be split or merged by overlap
        for i in range(len(det)):
            counts = np.bincount(maps[b][d["masks"][i]])
            j = int(counts.argmax()) - 1
            assert d["class_ids"][i] == cids[b][j]
            if counts.max() < counts.sum():
                continue                 # two touching blobs of one class merged: a mixed pose
            checked += 1
            t = truth[b]
            R_true = np_matrix(t["quaternions"][j])
            cosang = (np.trace(d["rotations"][i] @ R_true.T) - 1) / 2
            assert np.degrees(np.arccos(np.clip(cosang, -1, 1))) < 3
            assert np.isclose(d["translations"][i][2], np.exp(t["log_z"][j]), rtol=0.03)
            assert np.isclose(np.linalg.norm(d["extents"][i]), 1.0)
            assert d["scores"][i] > 0.99
    assert checked >= 4
    # intrinsics are an input: another K moves the translation, not the pixels
    dets_real = decode(out, REAL.resized(160, 120).K, min_area=30)
    assert np.allclose(dets_real[0].numpy()["centroids"], dets[0].numpy()["centroids"])
    assert not np.allclose(dets_real[0].numpy()["translations"], dets[0].numpy()["translations"])


@pytest.mark.gpu
def test_decode_on_cuda_matches_cpu():
    if not torch.cuda.is_available():
        pytest.skip("no CUDA")
    rng = np.random.default_rng(4)
    m, c = ellipse_scene(96, 128, 4, rng)
    out, _ = raw_outputs_from_instances(m[None], [c], rng, noise=0.0)
    K = CAMERA.resized(128, 96).K
    a = decode(out, K, min_area=20)[0].numpy()
    b = decode({k: v.cuda() for k, v in out.items()}, K, min_area=20)[0].numpy()
    assert np.array_equal(a["class_ids"], b["class_ids"])
    assert np.allclose(a["RTs"], b["RTs"], atol=1e-3)
