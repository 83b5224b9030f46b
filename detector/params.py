"""Detector parameters shared by every GMM variant (float, fixed point and RTL).

Values the paper gives: K mixtures (the hardware has 3), D = 2.5. The others (learning rate, thresholds,
initial weight and variance, median window, minimum object area) the paper leaves open; the defaults below are our
documented choices, swept on exports of the library scenarios (see docs/detector.md, "Parameters").
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class GmmParams:
    """Modified-GMM parameters. Intensities are 8-bit gray levels (0..255)."""

    k: int = 3  # Gaussians per pixel (paper's hardware: 3)
    alpha_w: float = 0.05  # weight learning rate α_w (eq. 2, 6); memory ~1/α_w = 20 frames
    d: float = 2.5  # match threshold in standard deviations (eq. 1, paper: 2.5)
    t: float = 35.0  # foreground threshold on |X - B| in gray levels (eq. 9)
    w0: float = 0.05  # weight of a new Gaussian (eq. 7)
    s0_sq: float = 225.0  # variance of a new Gaussian, gray levels² (eq. 7; s0 = 15)
    min_var: float = 16.0  # floor on s² so a perfectly flat background still matches noise (s >= 4)
    median_window: int = 3  # length of each 1-D binary median filter (odd); 5 erases objects under 3 px
    min_area_px: int = 4  # smallest 8-connected region reported as an object, pixels

    def __post_init__(self) -> None:
        checks = [
            (self.k >= 1 and self.k <= 8, "k in 1..8"),
            (0.0 < self.alpha_w < 1.0, "alpha_w in (0, 1)"),
            (self.d > 0, "d > 0"),
            (self.t >= 0, "t >= 0"),
            (0.0 < self.w0 < 1.0, "w0 in (0, 1)"),
            (self.s0_sq > 0, "s0_sq > 0"),
            (self.min_var > 0, "min_var > 0"),
            (self.median_window >= 1 and self.median_window % 2 == 1, "median_window odd and >= 1"),
            (self.min_area_px >= 1, "min_area_px >= 1"),
        ]
        for ok, expected in checks:
            if not ok:
                raise ValueError(f"GmmParams: expected {expected}, found {self!r}")

    @classmethod
    def from_kwargs(cls, **kwargs) -> GmmParams:
        """Build from keyword arguments, rejecting unknown names with a message listing the known ones."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"GmmParams: unknown parameter(s) {unknown}; expected some of {sorted(known)}")
        return cls(**kwargs)
