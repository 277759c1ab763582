"""The evaluation's figures: trajectory.png (paths on the satellite map) and error.png.

Both are drawn with matplotlib's Agg backend (no display needed) and kept below
MAX_PNG_BYTES: the satellite background is cropped to the paths' extent, and a figure
that is still too large is re-encoded with a 256-colour palette, then shrunk.
"""
import io
import math
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as path_effects  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar  # noqa: E402
from PIL import Image  # noqa: E402

from satloc.evaluation import CONVERGENCE_RADIUS_M  # noqa: E402
from satloc.tum import atomic_write_bytes  # noqa: E402

MAX_PNG_BYTES = 300_000  # "300 KB", read either way
DPI = 100
MAX_FIGURE_INCHES = 8.0

STYLE = {
    "ground_truth": dict(color="white", label="ground truth", lw=2.2, ls="-"),
    "vo": dict(color="#ff8c00", label="VO (anchored)", lw=1.5, ls="-"),
    "pf_online": dict(color="#00c8ff", label="PF online", lw=1.5, ls="-"),
    "pf_smoothed": dict(color="#ff3cff", label="PF smoothed", lw=1.5, ls="--"),
}


def nice_length(span):
    """A 1, 2 or 5 times a power of ten close to a fifth of span (for the scale bar)."""
    target = max(span / 5.0, 1e-3)
    power = 10 ** math.floor(math.log10(target))
    return min((m * power for m in (1, 2, 5, 10)), key=lambda v: abs(v - target))


def path_extent(paths, margin_fraction=0.08, min_margin_m=15.0):
    """(xmin, xmax, ymin, ymax) of all paths' x-y positions plus a margin."""
    xy = np.concatenate([p[:, :2] for p in paths])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    margin = max(min_margin_m, margin_fraction * float(np.max(hi - lo)))
    return lo[0] - margin, hi[0] + margin, lo[1] - margin, hi[1] + margin


def clip_extent(extent, keep):
    """extent cut down to keep (both xmin, xmax, ymin, ymax), so that one estimate that
    diverged far off the map does not shrink the map to a dot."""
    return (max(extent[0], keep[0]), min(extent[1], keep[1]),
            max(extent[2], keep[2]), min(extent[3], keep[3]))


def map_extent(bundle):
    """The satellite image's footprint in map metres (xmin, xmax, ymin, ymax)."""
    x0, y0 = bundle.origin[:2]
    return x0, x0 + bundle.width * bundle.resolution, y0, y0 + bundle.height * bundle.resolution


def satellite_crop(bundle, extent, max_pixels):
    """The part of the bundle's satellite image under extent, and its extent in metres.

    Returns (image, (left, right, bottom, top)) for imshow(origin='upper'), or None when
    the paths lie outside the image. The crop is shrunk (area averaging) to at most
    max_pixels a side, since a finer background than the figure only inflates the PNG.
    """
    import cv2

    res, (x0, y0), h, w = bundle.resolution, bundle.origin[:2], bundle.height, bundle.width
    c0 = int(np.clip(math.floor((extent[0] - x0) / res), 0, w))
    c1 = int(np.clip(math.ceil((extent[1] - x0) / res), 0, w))
    r0 = int(np.clip(math.floor(h - (extent[3] - y0) / res), 0, h))
    r1 = int(np.clip(math.ceil(h - (extent[2] - y0) / res), 0, h))
    if c1 - c0 < 2 or r1 - r0 < 2:
        return None
    crop = bundle.satellite[r0:r1, c0:c1]
    scale = max_pixels / max(crop.shape[:2])
    if scale < 1.0:
        size = (max(2, round(crop.shape[1] * scale)), max(2, round(crop.shape[0] * scale)))
        crop = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
    return crop, (x0 + c0 * res, x0 + c1 * res, y0 + (h - r1) * res, y0 + (h - r0) * res)


def _figure_png(fig, max_bytes=MAX_PNG_BYTES):
    """The figure as PNG bytes, palette-encoded and then shrunk until it fits max_bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    data = buf.getvalue()
    if len(data) <= max_bytes:
        return data
    image = Image.open(io.BytesIO(data)).convert("RGB")
    while True:
        out = io.BytesIO()
        image.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
            out, format="PNG", optimize=True)
        if out.tell() <= max_bytes or min(image.size) < 200:
            return out.getvalue()
        image = image.resize((int(image.width * 0.8), int(image.height * 0.8)), Image.LANCZOS)


def _outlined(width):
    return [path_effects.Stroke(linewidth=width + 1.6, foreground="black"), path_effects.Normal()]


def _north_arrow(ax):
    # The map frame is ENU, so north is +y, the top of the axes.
    ax.annotate("N", xy=(0.94, 0.95), xytext=(0.94, 0.80), xycoords="axes fraction",
                ha="center", va="center", fontsize=12, fontweight="bold", color="white",
                arrowprops=dict(facecolor="white", edgecolor="black", width=4, headwidth=12),
                path_effects=_outlined(1))


def plot_trajectory(path, ground_truth, estimates, bundle=None):
    """Writes trajectory.png: ground truth and estimates on the satellite map, in map metres.

    ground_truth: a Trajectory; estimates: {name: Trajectory} with names from STYLE
    (VO already anchored); bundle: a satloc.mapbundle.MapBundle or None (plain background).
    Returns the PNG's size in bytes.
    """
    paths = [ground_truth.positions] + [t.positions for t in estimates.values()]
    extent = path_extent(paths)
    if bundle is not None:
        # Show everything on the map and the whole ground truth, but not beyond.
        gt_box, map_box = path_extent([ground_truth.positions]), map_extent(bundle)
        extent = clip_extent(extent, (min(gt_box[0], map_box[0]), max(gt_box[1], map_box[1]),
                                      min(gt_box[2], map_box[2]), max(gt_box[3], map_box[3])))
    span_x, span_y = extent[1] - extent[0], extent[3] - extent[2]
    scale = MAX_FIGURE_INCHES / max(span_x, span_y)
    fig, ax = plt.subplots(figsize=(max(4.0, span_x * scale), max(4.0, span_y * scale) + 0.4))
    crop = satellite_crop(bundle, extent, MAX_FIGURE_INCHES * DPI) if bundle is not None else None
    if bundle is not None and crop is None:
        where = getattr(bundle, "folder", "the map bundle")
        warnings.warn(f"{where}: the paths lie outside the satellite image: "
                      "trajectory.png has no satellite background")
    if crop is not None:
        ax.imshow(crop[0], extent=crop[1], origin="upper", interpolation="bilinear", alpha=0.85)
        ax.set_facecolor("#404040")
    else:
        ax.set_facecolor("#6b6b6b")
        ax.grid(True, color="#8a8a8a", lw=0.5)
    for name, traj in [("ground_truth", ground_truth)] + list(estimates.items()):
        style = STYLE[name]
        ax.plot(traj.positions[:, 0], traj.positions[:, 1], zorder=3,
                path_effects=_outlined(style["lw"]), **style)
    ax.plot(*ground_truth.positions[0, :2], "o", color="white", mec="black", ms=7, zorder=4,
            label="start")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    bar = nice_length(span_x)
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{bar:g} m", "lower left", pad=0.5,
                                  color="black", frameon=True, size_vertical=span_y / 150))
    _north_arrow(ax)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    data = _figure_png(fig)
    atomic_write_bytes(path, data)
    return len(data)


def plot_errors(path, series):
    """Writes error.png: horizontal position and heading error against distance driven.

    series: {name: satloc.evaluation.Series}. Returns the PNG's size in bytes.
    """
    fig, (ax_pos, ax_head) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for name, s in series.items():
        style = dict(STYLE[name])
        style["color"] = {"vo": "#d27000", "pf_online": "#0077cc", "pf_smoothed": "#c000c0"}[name]
        ax_pos.plot(s.distance_m, s.errors_m, **style)
        ax_head.plot(s.distance_m, np.abs(s.heading_errors_deg), **style)
    ax_pos.axhline(CONVERGENCE_RADIUS_M, color="grey", ls=":", lw=1,
                   label=f"{CONVERGENCE_RADIUS_M:g} m (convergence)")
    ax_pos.set_ylabel("position error x-y (m)")
    ax_head.set_ylabel("|heading error| (deg)")
    ax_head.set_xlabel("distance driven along the ground truth (m)")
    # A floor on the axes' tops keeps rounding noise (1e-7 deg) from looking like a signal.
    for ax, floor in ((ax_pos, 2 * CONVERGENCE_RADIUS_M), (ax_head, 5.0)):
        ax.set_ylim(0, max(floor, ax.get_ylim()[1]))
        ax.grid(True, lw=0.5, alpha=0.6)
    ax_pos.legend(fontsize=8)
    fig.tight_layout()
    data = _figure_png(fig)
    atomic_write_bytes(path, data)
    return len(data)
