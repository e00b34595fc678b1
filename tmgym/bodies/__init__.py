"""Bodies: the shape, gravity and rotation of an asteroid behind one interface."""

from .base import Body, lat_lon_of, local_frame
from .ellipsoid import Ellipsoid
from .sites import SiteProperties, fibonacci_directions, fibonacci_sites, site_properties

__all__ = ["Body", "Ellipsoid", "SiteProperties", "fibonacci_directions", "fibonacci_sites", "lat_lon_of",
           "local_frame", "site_properties"]
