"""Marker design: the bag-of-balls restitution model, design-to-simulator link, drop-test analysis."""

from .bag_of_balls import MarkerImpact, simulate_marker_impact, total_restitution

__all__ = ["MarkerImpact", "simulate_marker_impact", "total_restitution"]
