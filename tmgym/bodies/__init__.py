"""Bodies: the shape, gravity and rotation of an asteroid behind one interface."""

from .base import Body, lat_lon_of, local_frame
from .ellipsoid import Ellipsoid

__all__ = ["Body", "Ellipsoid", "lat_lon_of", "local_frame"]
