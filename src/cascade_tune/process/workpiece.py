"""Workpiece: the 2-D contour of the material as a shapely polygon (Ju et al. 2022, Sect. 3.2).

"The workpiece contour is defined as a polygon." Any valid, non-empty shapely ``Polygon`` or
``MultiPolygon`` in metres (machine X/Y) is accepted; self-intersecting ("bow-tie"), empty or
zero-area geometry is an error (shapely's ``explain_validity`` is quoted in the message). The
axial depth of cut ``a_p`` of the 2-D layer can be stored with the workpiece (the slice of
material the cutter removes), so that ``simulate_process(program, cutter, workpiece,
material)`` needs nothing else.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from .._toml import CascadeTuneWarning, ParameterError

__all__ = ["Workpiece"]


@dataclass(frozen=True)
class Workpiece:
    """Material contour in machine coordinates (m).

    Parameters
    ----------
    polygon : shapely.Polygon or shapely.MultiPolygon
        The material. Must be valid and have positive area.
    a_p : float, optional
        Axial depth of cut of the layer being milled, m (> 0).
    name : str
        Free text (e.g. the material designation).
    """

    polygon: BaseGeometry
    a_p: float | None = None
    name: str = ""

    def __post_init__(self):
        g = self.polygon
        if not isinstance(g, Polygon | MultiPolygon):
            raise ParameterError(None, "workpiece.polygon",
                                 f"must be a shapely Polygon or MultiPolygon, got "
                                 f"{type(g).__name__}")
        if g.is_empty:
            raise ParameterError(None, "workpiece.polygon", "is empty")
        coords = shapely.get_coordinates(g)
        if not np.all(np.isfinite(coords)):
            raise ParameterError(None, "workpiece.polygon", "has non-finite coordinates")
        if not g.is_valid:
            raise ParameterError(None, "workpiece.polygon",
                                 f"is not a valid polygon: {shapely.is_valid_reason(g)} "
                                 "(self-intersecting outline? use shapely.make_valid or fix "
                                 "the vertex order)")
        if not g.area > 0:
            raise ParameterError(None, "workpiece.polygon", "has zero area")
        if self.a_p is not None and not (math.isfinite(self.a_p) and self.a_p > 0):
            raise ParameterError(None, "workpiece.a_p", f"must be > 0 m, got {self.a_p!r}")
        ext = np.ptp(coords, axis=0).max()
        if ext > 5.0:
            warnings.warn(f"workpiece is {ext:.3g} m across: coordinates must be in metres "
                          "(not mm)", CascadeTuneWarning, stacklevel=3)

    @classmethod
    def rectangle(
        cls,
        width: float,
        height: float,
        center: tuple[float, float] = (0.0, 0.0),
        angle_deg: float = 0.0,
        a_p: float | None = None,
        name: str = "",
    ) -> Workpiece:
        """A ``width`` x ``height`` rectangle (m) centred at ``center``, rotated by
        ``angle_deg`` counter-clockwise about its centre (negative = clockwise).

        The paper's part: ``Workpiece.rectangle(0.06, 0.06, center=..., angle_deg=-45)``
        (vice rotated 45 deg clockwise, Sect. 4).
        """
        if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
            raise ParameterError(None, "workpiece", f"width and height must be > 0 m, got "
                                 f"{width!r} x {height!r}")
        w, h = 0.5 * width, 0.5 * height
        a = math.radians(angle_deg)
        c, s = math.cos(a), math.sin(a)
        pts = [(-w, -h), (w, -h), (w, h), (-w, h)]
        ring = [(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in pts]
        return cls(Polygon(ring), a_p=a_p, name=name)

    @classmethod
    def from_coords(cls, coords, holes=(), a_p: float | None = None, name: str = ""):
        """A polygon from an (N, 2) sequence of vertices in m (and optional holes)."""
        return cls(Polygon(coords, holes), a_p=a_p, name=name)

    @property
    def area(self) -> float:
        """Area in m^2."""
        return float(self.polygon.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) in m."""
        return tuple(self.polygon.bounds)
