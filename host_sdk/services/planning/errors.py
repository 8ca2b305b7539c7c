"""Errors of the planning service: every bad input is a :class:`ValueError` subclass."""

from __future__ import annotations


class PlanningInputError(ValueError):
    """An argument of the planner is out of its domain (μ, points per edge, mode, dimensions)."""


class PolygonError(PlanningInputError):
    """The object outline cannot be planned on; the message says why and what to do."""


class TooFewVertices(PolygonError):
    """The outline has fewer than three distinct vertices."""


class DegeneratePolygon(PolygonError):
    """The outline has a zero-length edge, non-finite coordinates or no area."""


class SelfIntersectingPolygon(PolygonError):
    """Two non-adjacent edges of the outline cross or touch: the outline is not simple."""


class TooManyCandidates(PlanningInputError):
    """The requested search would exceed the candidate budget (memory and time)."""
