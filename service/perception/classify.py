"""Matching a measured segment against the catalog.

Features of a segment (all measured in the bin frame): the height of its top above
its support, the standard deviations of its silhouette along and across its principal
axis (projected onto the horizontal plane through its middle), and its chromaticity
(colour divided by brightness, so Lambert shading cancels). For each catalog type the
expected values follow from its shape and dimensions (an ellipse of axes L, W has
standard deviations L/4, W/4; a rectangle L/sqrt(12), W/sqrt(12)) and, where known,
its reference colour (a type without one pays ``unknown_colour_chi2``). The misfit of a type is a chi-square over the features with
tolerances that grow with size; the confidence is the type's share of the likelihood
(``exp(-chi2/2)``, uniform prior) times a goodness of fit ``exp(-chi2 / fit_scale)``.
A segment whose best chi-square exceeds ``max_chi2`` is unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from service.domain.catalog import CatalogEntry

_SPREAD = {"sphere": 0.25, "ellipsoid": 0.25, "cylinder": 1.0 / math.sqrt(12.0), "box": 1.0 / math.sqrt(12.0)}
#: Share of the full height that the 95th percentile of a shape's visible top reaches.
_TOP_SHARE = {"sphere": 0.985, "ellipsoid": 0.985, "cylinder": 0.995, "box": 1.0}


@dataclass(frozen=True)
class Features:
    """Measured features of one segment (m; chromaticity sums to 1, or None)."""

    height: float
    sd_major: float
    sd_minor: float
    chroma: np.ndarray | None


@dataclass(frozen=True)
class Match:
    type: str | None
    confidence: float
    chi2: float
    length: float
    width: float


def chromaticity(rgb: np.ndarray | tuple) -> np.ndarray | None:
    """(3,) colour / sum of its channels; None for (near) black."""
    c = np.asarray(rgb, dtype=np.float64)
    s = float(c.sum())
    if s < 30.0:
        return None
    return c / s


@dataclass(frozen=True)
class Classifier:
    """Catalog matcher (module docstring). Tolerances: absolute (m) + relative."""

    colours: Mapping[str, tuple[int, int, int]] | None = None
    height_tol: float = 0.004
    height_rel: float = 0.08
    spread_tol: float = 0.0025
    spread_rel: float = 0.08
    chroma_tol: float = 0.03
    unknown_colour_chi2: float = 4.0
    max_chi2: float = 60.0
    fit_scale: float = 24.0

    def expected(self, entry: CatalogEntry) -> tuple[float, float, float]:
        k = _SPREAD[entry.shape]
        return entry.height * _TOP_SHARE[entry.shape], k * entry.length, k * entry.width

    def chi2(self, f: Features, catalog: Mapping[str, CatalogEntry]) -> dict[str, float]:
        out: dict[str, float] = {}
        for name, entry in catalog.items():
            h, sa, sb = self.expected(entry)
            c = ((f.height - h) / (self.height_tol + self.height_rel * h)) ** 2
            c += ((f.sd_major - sa) / (self.spread_tol + self.spread_rel * sa)) ** 2
            c += ((f.sd_minor - sb) / (self.spread_tol + self.spread_rel * sb)) ** 2
            if self.colours is not None and f.chroma is not None:
                rc = chromaticity(self.colours[name]) if name in self.colours else None
                if rc is not None:
                    c += float(((f.chroma - rc) ** 2).sum()) / self.chroma_tol**2
                else:  # a type of unknown colour must not win by skipping the term
                    c += self.unknown_colour_chi2
            out[name] = float(c)
        return out

    def match(self, f: Features, catalog: Mapping[str, CatalogEntry]) -> Match:
        if not catalog:
            return Match(None, 0.0, math.inf, 0.0, 0.0)
        chi = self.chi2(f, catalog)
        best = min(chi, key=chi.get)
        c_best = chi[best]
        if not math.isfinite(c_best) or c_best > self.max_chi2:
            return Match(None, 0.0, c_best if math.isfinite(c_best) else 1e9, 4.0 * f.sd_major, 4.0 * f.sd_minor)
        lik = np.exp(-0.5 * (np.array(list(chi.values())) - c_best))
        share = 1.0 / float(lik.sum())
        conf = share * math.exp(-c_best / self.fit_scale)
        entry = catalog[best]
        k = _SPREAD[entry.shape]
        return Match(best, float(min(1.0, max(0.01, conf))), c_best, f.sd_major / k, f.sd_minor / k)


def symmetric_yaw(shape: str, yaw: float) -> float:
    """Yaw wrapped to a shape's symmetry: 0 for spheres, [-pi/2, pi/2) for the others."""
    if shape == "sphere":
        return 0.0
    return (yaw + 0.5 * math.pi) % math.pi - 0.5 * math.pi
