"""What every library's adapter provides to the benchmark driver."""

import numpy as np

# Every library gets this many threads, set through its own control.
THREADS = 2


def full_origins(rays):
    """The (N, 3) origins of a ray set whose origin may be one (3,) eye."""
    directions = rays["directions"].reshape(-1, 3)
    return np.ascontiguousarray(np.broadcast_to(rays["origins"], directions.shape))


class Backend:
    """A library under test. The driver times `build` and `cast` / `contains`, and
    nothing else: `prepare` puts the common float64 arrays into the layout the library
    reads best (untimed, as a user would keep their data), `hits` turns its outputs
    into per-ray t and triangle index for the comparison (untimed).

    `variants` maps a ray kind ("camera", "random") to the settings worth trying; the
    driver keeps the fastest. `contains_variants` is None for libraries without an
    inside test; each of its settings is reported as its own row."""

    name = ""
    variants = {"camera": [{}], "random": [{}]}
    contains_variants = None

    def build(self, vertices, faces):
        """Builds the library's scene of one mesh; returns what `cast` needs."""
        raise NotImplementedError

    def prepare(self, rays, settings):
        """The ray set in this library's input layout."""
        raise NotImplementedError

    def cast(self, scene, prepared, settings):
        """First hits of the prepared rays, as the library's numpy outputs."""
        raise NotImplementedError

    def hits(self, outputs, rays):
        """(t float64 (N,), inf on a miss; triangle int64 (N,), -1 on a miss)."""
        raise NotImplementedError

    def prepare_points(self, points, settings):
        """Query points in this library's input layout."""
        return points

    def contains(self, scene, prepared, settings):
        """Whether each point is inside the mesh, as a numpy bool array."""
        raise NotImplementedError
