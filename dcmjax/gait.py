"""Gait timing and foot shapes.

``Gait`` holds the durations and the CoM height of the walk; the DCM time constant
``b = sqrt(com_height / gravity)`` is derived from it (Sec. II of the paper).
``FootShape`` is a convex polygon in the foot frame, centred on the foot centre
(where the VRP waypoint of eq. (2) sits). Both are pytrees whose leaves are traced
values: they can be swept with ``vmap`` and differentiated with ``grad``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from . import polygon
from ._validate import check_finite, check_positive, check_shape, concrete


class Gait(NamedTuple):
    """Timing of a walk (all in seconds / metres / m s^-2, scalars).

    t_ss: single-support duration T_SS.
    t_ds: double-support duration T_DS.
    com_height: average CoM height above the ground, Delta z.
    gravity: gravitational acceleration g.
    t_start: duration of the start phase (weight shift from standing on both feet to
        the first stance foot; see ``dcm.py``).
    """

    t_ss: float = 0.5
    t_ds: float = 0.1
    com_height: float = 0.9
    gravity: float = 9.81
    t_start: float = 1.0

    @property
    def b(self):
        """DCM time constant b = sqrt(Delta z / g) [s]."""
        return jnp.sqrt(jnp.asarray(self.com_height) / jnp.asarray(self.gravity))

    @property
    def t_step(self):
        """Duration of one step (single support + double support) [s]."""
        return jnp.asarray(self.t_ss) + jnp.asarray(self.t_ds)

    def single_support_start(self, step: int) -> float:
        """Time [s] at which the single support of walking step ``step`` (>= 1) begins:
        after the start phase and ``step - 1`` whole steps. A Python float, for concrete
        gaits (set-up code, experiments); traced code uses :func:`dcmjax.dcm.phase_at`."""
        return float(self.t_start) + (step - 1) * (float(self.t_ss) + float(self.t_ds))

    def validate(self) -> "Gait":
        for name in self._fields:
            check_shape(f"gait.{name}", getattr(self, name), ())
            check_positive(f"gait.{name}", getattr(self, name))
        return self


class FootShape(NamedTuple):
    """Convex foot polygon in the foot frame, CCW vertices, shape (N, 2) [m].

    Build it with :meth:`rectangle` (differentiable in length and width),
    :meth:`from_vertices` or :meth:`from_halfspaces`.
    """

    vertices: jnp.ndarray

    @classmethod
    def rectangle(cls, length, width) -> "FootShape":
        """Rectangle of full ``length`` (x) and ``width`` (y), centred on the foot centre.

        The paper's virtual foot is ``rectangle(0.10, 0.06)``, TORO's foot
        ``rectangle(0.19, 0.095)``.
        """
        check_shape("foot.length", length, ())
        check_shape("foot.width", width, ())
        check_positive("foot.length", length)
        check_positive("foot.width", width)
        return cls(polygon.rectangle(0.5 * length, 0.5 * width))

    @classmethod
    def from_vertices(cls, vertices) -> "FootShape":
        """Convex polygon from its vertices (any order; the convex hull is taken)."""
        v = np.asarray(vertices, dtype=float)
        check_shape("foot.vertices", v, (None, 2))
        check_finite("foot.vertices", v)
        hull = polygon.convex_hull(v)
        if len(hull) < 3 or polygon.area_np(hull) <= 0:
            raise ValueError("foot.vertices: polygon has no area")
        if not polygon.contains_np(hull, np.zeros(2)):
            raise ValueError("foot.vertices: the foot centre (origin) must lie inside the polygon")
        return cls(jnp.asarray(hull))

    @classmethod
    def from_halfspaces(cls, a, b) -> "FootShape":
        """Convex polygon {x | a @ x <= b} (H-representation), ``a`` (M, 2), ``b`` (M,)."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        check_shape("foot.a", a, (None, 2))
        check_shape("foot.b", b, (a.shape[0],))
        check_finite("foot.a", a)
        check_finite("foot.b", b)
        if np.any(b <= 0):
            raise ValueError("foot.b: must be > 0 (the origin must lie strictly inside)")
        return cls.from_vertices(polygon.halfspaces_to_vertices(a, b))

    def validate(self) -> "FootShape":
        check_shape("foot.vertices", self.vertices, (None, 2))
        v = concrete(self.vertices)
        if v is not None:
            check_finite("foot.vertices", v)
            if polygon.area_np(v) <= 0:
                raise ValueError(
                    "foot.vertices: foot size must be > 0 (polygon needs positive area, CCW order)"
                )
        return self

    def scaled(self, s) -> "FootShape":
        return FootShape(self.vertices * s)
