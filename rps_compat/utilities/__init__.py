"""Helper modules with the official ``rps.utilities`` paths.

``transformations``, ``controllers``, ``misc``, ``graph`` (both generations),
``sensors`` (v2) and ``barrier_certificates`` (both generations).
"""
