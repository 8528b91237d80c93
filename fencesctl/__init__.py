"""fencesctl: recorded logs -> Fences (free-space polygons and obstacle polylines).

Layers import one way: ``cli -> pipeline -> {io, algorithms} -> core``; the algorithm
packages (``sensors``, ``fusion``, ``extraction``, ``metrics``, ``simulation``) never import
an I/O library.
"""

__version__ = "0.1.0"
