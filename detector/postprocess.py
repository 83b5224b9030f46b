"""Post-processing shared by every detector: two 1-D binary median filters and the object finder.

Both are defined exactly here, because the fixed-point golden model and the RTL core reproduce them bit for bit:

* Median filter (counter based, paper Fig. 10): for a window of odd length N, the output pixel is 1 when more than
  N // 2 of the N input pixels centred on it are 1. Pixels outside the frame count as 0. The horizontal filter runs
  first, the vertical filter on its output.
* Object finder: 8-connected regions of 1-pixels; each region with at least ``min_area_px`` pixels gives a Box
  (inclusive bounds, ``area_px`` = its pixel count). Boxes are sorted by (y0, x0, y1, x1, area_px).
"""

from __future__ import annotations

import cv2
import numpy as np

from detector.types import Box


def median_1d(bw: np.ndarray, window: int, axis: int) -> np.ndarray:
    """Counter-based binary median along ``axis`` of a (H, W) bool/uint8 image; returns bool (H, W)."""
    if window == 1:
        return bw.astype(bool)
    half = window // 2
    x = bw.astype(np.int32)
    pad = [(0, 0), (0, 0)]
    pad[axis] = (half + 1, half)
    c = np.cumsum(np.pad(x, pad), axis=axis)
    n = x.shape[axis]
    hi = np.take(c, np.arange(window, window + n), axis=axis)
    lo = np.take(c, np.arange(0, n), axis=axis)
    return (hi - lo) > half


def two_1d_median(bw: np.ndarray, window: int) -> np.ndarray:
    """Horizontal then vertical counter-based binary median; (H, W) → bool (H, W).

    Same result as ``median_1d(median_1d(bw, window, axis=1), window, axis=0)`` (tests/test_postprocess.py checks
    it, and tests/test_gmm.py checks the equality on random images); computed by a numba kernel with running counters (one pass per direction, no cumulative-sum arrays), which
    is several times faster at 720p and keeps the detectors' post-processing cheaper than the GMM itself.
    """
    if window == 1:
        return bw.astype(bool)
    from detector._kernels import two_1d_median_u8  # deferred: importing numba kernels costs ~0.3 s

    b = bw if bw.dtype == np.bool_ else bw != 0
    return two_1d_median_u8(np.ascontiguousarray(b).view(np.uint8), int(window))


def find_objects(mask: np.ndarray, min_area_px: int) -> tuple[Box, ...]:
    """Boxes of the 8-connected regions of ``mask`` ((H, W) bool) with at least ``min_area_px`` pixels."""
    # Label only the bounding rectangle of the foreground (regions and their boxes are unchanged by the crop, the
    # offsets are added back): detection masks are sparse, and labelling a whole 720p frame costs ~4 ms.
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return ()
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    oy, ox = int(rows[0]), int(cols[0])
    crop = mask[oy:int(rows[-1]) + 1, ox:int(cols[-1]) + 1]
    n, _labels, st, _c = cv2.connectedComponentsWithStats(crop.astype(np.uint8), connectivity=8)
    boxes = []
    for i in range(1, n):
        area = int(st[i, cv2.CC_STAT_AREA])
        if area < min_area_px:
            continue
        x0, y0 = int(st[i, cv2.CC_STAT_LEFT]) + ox, int(st[i, cv2.CC_STAT_TOP]) + oy
        boxes.append(Box(x0, y0, x0 + int(st[i, cv2.CC_STAT_WIDTH]) - 1, y0 + int(st[i, cv2.CC_STAT_HEIGHT]) - 1, area))
    boxes.sort(key=lambda b: (b.y0, b.x0, b.y1, b.x1, b.area_px))
    return tuple(boxes)
