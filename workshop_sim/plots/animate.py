"""``animation.gif``: the AGVs moving over the map, as an animated GIF written with Pillow.

The number of frames is bounded (``max_frames``), whatever the length of the
run: frames are spread evenly over the trace, so a long run plays faster
rather than producing a huge file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workshop_sim.plots.derive import Results, positions_at, routes
from workshop_sim.plots.layout import draw_map, draw_stations, layout_figsize, results_grid
from workshop_sim.plots.style import agv_colors, legend_outside

#: Default bound on the number of frames of an animation.
MAX_FRAMES = 120


def frame_times(end: float, max_frames: int = MAX_FRAMES, step: float = 0.25) -> np.ndarray:
    """Frame times from 0 to ``end``: every ``step`` T, thinned to at most ``max_frames``.

    Examples
    --------
    >>> frame_times(1.0).tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> len(frame_times(1000.0, max_frames=50))
    50
    """
    n = int(np.floor(end / step + 1e-9)) + 1
    n = max(2, min(n, max_frames))
    return np.linspace(0.0, end, n)


def write_animation(
    results: Results,
    path: str | Path,
    *,
    max_frames: int = MAX_FRAMES,
    fps: int = 8,
    dpi: int = 72,
):
    """Write ``path`` as an animated GIF of the run and return the figure used.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from workshop_sim.core.trace import Move
    >>> r = Results(Path("."), [Move("A", "J", (0, 0), (0, 1), 0.0, 1.0)], [])
    >>> out = Path(tempfile.mkdtemp()) / "a.gif"
    >>> fig = write_animation(r, out, max_frames=3)
    >>> fig.chart_artists["frames"], out.stat().st_size > 0
    (3, True)
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from PIL import Image

    grid, _real = results_grid(results)
    fig = Figure(figsize=layout_figsize(grid), layout="constrained")
    ax = fig.add_subplot()
    draw_map(ax, grid)
    draw_stations(ax, results.scenario.get("stations", []), labels=False)
    colors = agv_colors(results.agvs)
    agvs = [a for a in results.agvs if a in routes(results.moves)]
    for agv, cells in routes(results.moves).items():
        ax.plot(
            [c for _r, c in cells], [r for r, _c in cells], color=colors[agv], alpha=0.25, zorder=2
        )
    times = frame_times(results.end, max_frames)
    pos = positions_at(results.moves, agvs, times)
    dots = ax.scatter(
        pos[:, 0, 1],
        pos[:, 0, 0],
        s=120,
        c=[colors[a] for a in agvs],
        edgecolors="black",
        zorder=7,
    )
    handles = [
        Line2D(
            [], [], marker="o", color=colors[a], markeredgecolor="black", linestyle="none", label=a
        )
        for a in agvs
    ]
    if handles:
        legend_outside(ax, handles, title="AGV")
    # Lay the figure out and render the static part once, then per frame only
    # restore it and draw the moving dots and the clock (blitting).
    # matplotlib's PillowWriter re-renders the whole figure for every frame,
    # about ten times slower; Pillow writes the GIF from the blitted frames.
    # A figure-level title: an axes title is moved about when hidden.
    title = fig.suptitle(f"t = {times[-1]:.1f} T")
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    fig.set_layout_engine("none")
    dots.set_visible(False)
    title.set_visible(False)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    dots.set_visible(True)
    title.set_visible(True)
    frames = []
    palette = None
    for j, t in enumerate(times):
        canvas.restore_region(background)
        dots.set_offsets(np.column_stack([pos[:, j, 1], pos[:, j, 0]]))
        title.set_text(f"t = {t:.1f} T")
        ax.draw_artist(dots)
        fig.draw_artist(title)
        image = Image.frombuffer(
            "RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1
        ).convert("RGB")
        # One palette for every frame (from the first, where every AGV shows):
        # cheaper than an adaptive palette per frame and no colour flicker.
        if palette is None:
            palette = image.quantize(colors=128, dither=Image.Dither.NONE)
        frames.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    frames[0].save(
        Path(path),
        format="GIF",
        save_all=True,
        append_images=frames[1:],
        duration=int(1000 / fps),
        loop=0,
        optimize=False,
    )
    fig.chart_artists = {"frames": len(times), "agvs": agvs}
    return fig
