"""A quick look at a frame with matplotlib (python3-matplotlib), for notebooks and scripts.

In Jupyter, `sphclient.plot_frame(frame)` as a cell's last line draws the frame inline. In a
script, pass an Axes of your own, or save and close the one returned:

    ax = sphclient.plot_frame(frame, color_by="pressure")
    ax.figure.savefig("frame.png"); matplotlib.pyplot.close(ax.figure)
"""
import numpy as np

from .frames import FIELD_UNITS


def _color_values(frame, color_by):
    """The per-particle values to colour by and their label, or (None, None)."""
    if color_by is None:
        color_by = next((f for f in ("pressure", "velocity", "density")
                         if frame.arrays.get(f) is not None), None)
        if color_by is None:
            return None, None
    name = "speed" if color_by == "velocity" else color_by
    source = "velocity" if name == "speed" else name
    values = frame.arrays.get(source)
    if values is None:
        raise ValueError(f"color_by: the frame has no {source} (it carries "
                         f"{', '.join(frame.arrays)}); request it in fields")
    if values.ndim == 2:
        values = np.linalg.norm(values, axis=1) if name == "speed" else values[:, 0]
    unit = FIELD_UNITS.get(name, "")
    return values, f"{name} [{unit}]" if unit else name


def plot_frame(frame, color_by=None, ax=None, vmin=None, vmax=None, cmap="viridis", size=None):
    """Draws a Frame's particles: 2D as a scatter in x-y, 3D as a 3D scatter, coloured by a
    field (color_by: "pressure", "velocity" (its magnitude), "density", "kind", "id"; default
    the first of pressure, velocity, density the frame has) with a labelled colour bar over
    [vmin, vmax] (default the frame's 0.5th to 99.5th percentile, the bar's arrows marking
    values beyond; fix both to compare frames), titled with the time and step. 3D axes are
    scaled equally. Returns the matplotlib Axes (a new figure from pyplot when ax is None)."""
    if frame.position is None:
        raise ValueError("plot_frame: the frame has no position; request it in fields")
    x = frame.position
    values, label = _color_values(frame, color_by)
    if ax is None:
        import matplotlib.pyplot as plt
        fig = plt.figure(figsize=(7, 5))
        ax = fig.add_subplot(projection="3d" if frame.dimension == 3 else None)
    if size is None:
        size = float(np.clip(4e4 / max(1, len(x)), 0.5, 30.0))
    kwargs = dict(s=size, linewidths=0)
    extend = "neither"
    if values is not None:
        # Automatic range: the 0.5th to 99.5th percentile, so that a few pressure spikes at a
        # wall do not wash out the rest; the colour bar's arrows say when values lie beyond.
        finite = values[np.isfinite(values)]
        if finite.size:
            lo, hi = np.percentile(finite, [0.5, 99.5])
            vmin = lo if vmin is None else vmin
            vmax = hi if vmax is None else vmax
            below, above = finite.min() < vmin, finite.max() > vmax
            extend = {(True, True): "both", (True, False): "min",
                      (False, True): "max"}.get((below, above), "neither")
        kwargs.update(c=values, cmap=cmap, vmin=vmin, vmax=vmax)
    if frame.dimension == 3:
        if not hasattr(ax, "zaxis"):
            raise ValueError("plot_frame: a 3D frame needs an Axes with projection='3d'")
        points = ax.scatter(x[:, 0], x[:, 1], x[:, 2], **kwargs)
        ax.set_zlabel("z [m]")
        extent = np.ptp(x, axis=0) if len(x) else np.ones(3)
        ax.set_box_aspect(np.maximum(extent, 1e-3 * max(extent.max(), 1e-300)))  # equal axes
    else:
        points = ax.scatter(x[:, 0], x[:, 1], **kwargs)
        ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"t = {frame.time:.4g} s, step {frame.step}, {frame.num_particles} particles")
    if values is not None:
        ax.figure.colorbar(points, ax=ax, label=label, shrink=0.8, extend=extend,
                           pad=0.12 if frame.dimension == 3 else 0.05)
    return ax
