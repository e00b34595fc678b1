"""Marker design: the bag-of-balls restitution model, design-to-simulator link, drop-test analysis."""

from .bag_of_balls import MarkerImpact, simulate_marker_impact, total_restitution
from .design import MarkerDesign, RestitutionSpread, balls_for_target, restitution_spread
from .droptest import RestitutionEstimate, estimate_restitution, spring_compression_for_speed, spring_ejection_speed

__all__ = [
    "MarkerDesign", "MarkerImpact", "RestitutionEstimate", "RestitutionSpread", "balls_for_target",
    "estimate_restitution", "restitution_spread", "simulate_marker_impact", "spring_compression_for_speed",
    "spring_ejection_speed", "total_restitution",
]
