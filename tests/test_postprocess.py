"""Contracts of the shared post-processing (the fixed-point model and the RTL core reproduce it bit for bit)."""

import numpy as np
import pytest

from detector.postprocess import find_objects, median_1d, two_1d_median
from detector.types import Box


def _median_1d_reference(bw: np.ndarray, window: int, axis: int) -> np.ndarray:
    """Direct definition: count ones in the centred window, outside the frame counts as 0."""
    x = np.moveaxis(bw.astype(int), axis, -1)
    half = window // 2
    out = np.zeros(x.shape, bool)
    n = x.shape[-1]
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        out[..., i] = x[..., lo:hi].sum(axis=-1) > half
    return np.moveaxis(out, -1, axis)


@pytest.mark.parametrize("window", [1, 3, 5, 7])
@pytest.mark.parametrize("axis", [0, 1])
def test_median_matches_counter_definition(window, axis):
    rng = np.random.default_rng(window * 10 + axis)
    bw = rng.random((23, 31)) < 0.4
    np.testing.assert_array_equal(median_1d(bw, window, axis), _median_1d_reference(bw, window, axis))


def test_two_1d_median_removes_isolated_pixels_and_keeps_blobs():
    bw = np.zeros((40, 40), bool)
    bw[5, 5] = True  # salt noise
    bw[20:30, 10:20] = True  # an object
    out = two_1d_median(bw, 5)
    assert not out[5, 5]
    assert out[22:28, 12:18].all()


def test_find_objects_8_connectivity_min_area_and_order():
    m = np.zeros((20, 20), bool)
    m[2, 2] = m[3, 3] = m[4, 4] = True  # diagonal chain: one region under 8-connectivity
    m[10:12, 15:18] = True  # 6 pixels
    m[15, 1] = True  # single pixel, below min area
    boxes = find_objects(m, min_area_px=2)
    assert boxes == (Box(2, 2, 4, 4, 3), Box(15, 10, 17, 11, 6))


def test_box_overlap_and_iou():
    a, b, c = Box(0, 0, 9, 9), Box(5, 5, 14, 14), Box(10, 0, 12, 3)
    assert a.overlaps(b) and not a.overlaps(c)
    assert a.iou(b) == pytest.approx(25 / 175)
