"""Bodies: the shape, gravity and rotation of an asteroid behind one interface."""

from .base import Body, lat_lon_of, local_frame
from .ellipsoid import Ellipsoid
from .embedded import embedded_irregular
from .field_grid import FieldGrid, FieldGridSpec
from .mesh_io import MeshError
from .polyhedron import Polyhedron
from .registry import load_body
from .sites import SiteProperties, fibonacci_directions, fibonacci_sites, site_properties

__all__ = ["Body", "Ellipsoid", "FieldGrid", "FieldGridSpec", "MeshError", "Polyhedron", "SiteProperties",
           "embedded_irregular", "fibonacci_directions", "fibonacci_sites", "lat_lon_of", "load_body", "local_frame",
           "site_properties"]
