import numpy as np
import pytest
import torch
from scipy import ndimage

from fastposecnn.postprocess import break_masks, connected_components, instances_from_map


def _partition_matches_scipy(class_map):
    """Our components equal scipy's per-class 4-connected labels, as partitions."""
    cm = torch.from_numpy(class_map)
    pix, comp, n = connected_components(cm)
    ours = np.full(class_map.size, -1)
    ours[pix.numpy()] = comp.numpy()
    ours = ours.reshape(class_map.shape)
    total = 0
    for b in range(class_map.shape[0]):
        for c in np.unique(class_map[b]):
            if c == 0:
                continue
            lab, k = ndimage.label(class_map[b] == c)  # default structure: 4-connectivity
            total += k
            for j in range(1, k + 1):
                ids = np.unique(ours[b][lab == j])
                assert len(ids) == 1 and ids[0] >= 0
                assert np.array_equal(ours[b] == ids[0], lab == j)
    assert n == total
    assert np.all(ours[class_map == 0] == -1)


def test_random_class_maps_match_scipy():
    rng = np.random.default_rng(1)
    for trial in range(5):
        noise = rng.random((3, 37, 53))
        smooth = ndimage.uniform_filter(noise, size=(1, 5, 5))
        class_map = np.digitize(smooth, np.quantile(smooth, [0.4, 0.6, 0.8])).astype(np.int64)
        _partition_matches_scipy(class_map)


def test_snake_and_spiral_shapes_match_scipy():
    cm = np.zeros((1, 31, 31), np.int64)
    cm[0, ::4, :] = 2
    cm[0, :, 0] = 2
    cm[0, 2::4, -1] = 2
    cm[0, 1::4, -1] = 2
    cm[0, 3::4, 10] = 3
    _partition_matches_scipy(cm)


def test_touching_and_separate_blobs():
    cm = np.zeros((1, 20, 30), np.int64)
    cm[0, 2:8, 2:8] = 1        # two touching blobs of the same class: merge
    cm[0, 2:8, 8:12] = 1
    cm[0, 10:15, 2:7] = 4      # touches nothing
    cm[0, 10:15, 7:12] = 5     # touches the class-4 blob: another class, stays apart
    cm[0, 16, 20] = 6          # diagonal neighbours are not 4-connected
    cm[0, 17, 21] = 6
    inst = break_masks(torch.from_numpy(cm), min_area=1)
    assert inst.count == 5
    assert inst.class_ids.tolist() == [1, 4, 5, 6, 6]
    assert inst.areas.tolist() == [60, 25, 25, 1, 1]
    labels = inst.labels[0].numpy()
    assert np.all(labels[2:8, 2:12] == 1) and np.all(labels[10:15, 7:12] == 3)


def test_min_area_drops_small_components_and_numbers_across_batch():
    cm = np.zeros((2, 16, 16), np.int64)
    cm[0, 1:3, 1:3] = 2        # area 4: dropped
    cm[0, 5:12, 5:12] = 3
    cm[1, 0:6, 0:6] = 1
    inst = break_masks(torch.from_numpy(cm), min_area=5)
    assert inst.count == 2
    assert inst.batch_index.tolist() == [0, 1]
    assert inst.class_ids.tolist() == [3, 1]
    assert int((inst.labels[0] > 0).sum()) == 49
    assert np.array_equal(inst.pixel_instance.numpy(), np.repeat([0, 1], [49, 36]))
    assert inst.offsets.tolist() == [0, 49]


def test_empty_class_map():
    inst = break_masks(torch.zeros(2, 8, 8, dtype=torch.int64))
    assert inst.count == 0 and inst.pixel_index.numel() == 0


def test_instances_from_map_uses_given_ids():
    imap = np.zeros((2, 6, 6), np.int64)
    cmap = np.zeros_like(imap)
    imap[0, :2, :2], cmap[0, :2, :2] = 7, 2
    imap[0, 3:, 3:], cmap[0, 3:, 3:] = 3, 5
    imap[1, 1:4, 1:4], cmap[1, 1:4, 1:4] = 7, 1
    inst = instances_from_map(torch.from_numpy(imap), torch.from_numpy(cmap))
    assert inst.count == 3
    assert inst.batch_index.tolist() == [0, 0, 1]
    assert inst.class_ids.tolist() == [5, 2, 1]        # image 0: id 3 before id 7
    assert inst.areas.tolist() == [9, 4, 9]


@pytest.mark.gpu
def test_components_on_cuda_match_cpu():
    if not torch.cuda.is_available():
        pytest.skip("no CUDA")
    rng = np.random.default_rng(2)
    cm = torch.from_numpy(rng.integers(0, 3, (2, 40, 40)))
    a = break_masks(cm, 2)
    b = break_masks(cm.cuda(), 2)
    assert torch.equal(a.labels, b.labels.cpu())
