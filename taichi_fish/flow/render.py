"""Stream-function figures and animations of a run (paper Figs. 3-6; MODEL.md sections 1-3, 8).

Panel (a): psi = Im W (:mod:`taichi_fish.flow.stream`) as a colour field, red positive and blue
negative with symmetric limits, the foil filled, the vortices drawn as ``x`` (counter-clockwise,
gamma < 0) and ``o`` (clockwise, gamma > 0; Gamma = -2 pi gamma, MODEL.md section 3), and the
path of the body-frame origin up to that instant (from ``DIR/trajectory.csv``).
Panel (b), seeking runs only (``gait.kind`` source_seeking / path_following): the signal field
J (darker = higher), the target or the path curve x = P(y), the body's path and the foil.

Input is a run folder: ``DIR/snapshots/*.npz`` (:mod:`taichi_fish.flow.snapshots`), optional
``DIR/config.toml`` (foil, gait kind, field, arch) and ``DIR/trajectory.csv``.

CLI (registered by :func:`add_render_commands`):

* ``taichi-fish render DIR --t 1.0,2.0 --out fig.png``: ONE image, one row of panels per
  requested time (the snapshot nearest each time); without ``--t`` the last snapshot.
* ``taichi-fish animate DIR --out run.gif`` (or ``.mp4`` with imageio-ffmpeg): every snapshot
  (``--every K`` takes every K-th) as one frame, with colour limits fixed over the animation.

Extent: by default a box of half-width ``--view`` (default 6 r_c) around the body's centroid,
set back a little against the heading so the nearby wake shows, widened to the panel's aspect;
``--extent xmin,xmax,ymin,ymax`` fixes it. Colour limits: ``--vmax`` or the 99th percentile of
|psi| (animations: the largest such value over a few sampled frames).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..base.atomic_io import atomic_path  # noqa: E402
from ..base.errors import BadFileError, ConfigError  # noqa: E402
from ..model.shape import Shape  # noqa: E402
from .plotting import draw_foil, foil_outline  # noqa: E402
from .snapshots import Snapshot, snapshot_dir, snapshot_times  # noqa: E402

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

SEEKING_KINDS = ("source_seeking", "path_following")
PANEL_WIDTH = 640  # default pixels per panel column
PANEL_HEIGHT = 540  # default pixels per panel row


# --- options ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RenderOptions:
    """Grid, extent, colour limits and image size of a render (names as on the CLI).

    ``nx`` psi columns (``ny`` rows; ``None``: square pixels for the extent); ``extent`` world
    box (``None``: follows the body, half-width ``view``); ``vmax`` symmetric psi limit
    (``None``: automatic); ``width`` x ``height`` the whole image in pixels (``None``:
    PANEL_WIDTH per column, PANEL_HEIGHT per row); ``field_n`` grid of the J panel.
    """

    nx: int = 400
    ny: int | None = None
    extent: tuple[float, float, float, float] | None = None
    vmax: float | None = None
    view: float | None = None
    width: int | None = None
    height: int | None = None
    dpi: int = 100
    field_n: int = 300
    cmap: str = "RdBu_r"

    def check(self) -> None:
        """Raise ConfigError naming the option for any bad value."""
        _positive_int("--nx", self.nx)
        if self.ny is not None:
            _positive_int("--ny", self.ny)
        for name, v in (("--width", self.width), ("--height", self.height)):
            if v is not None:
                _positive_int(name, v)
        _positive_int("--dpi", self.dpi)
        _positive_int("field_n", self.field_n)
        if self.extent is not None:
            check_extent(self.extent)
        for name, v in (("--vmax", self.vmax), ("--view", self.view)):
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")


def _positive_int(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
        raise ConfigError(f"{name} must be a positive integer, got {v!r}")


def check_extent(extent: Sequence[float]) -> tuple[float, float, float, float]:
    """Validate ``(xmin, xmax, ymin, ymax)``: four finite numbers, xmin < xmax, ymin < ymax."""
    try:
        vals = tuple(float(v) for v in extent)
    except (TypeError, ValueError):
        raise ConfigError(f"--extent must be xmin,xmax,ymin,ymax (four numbers), got {extent!r}"
                          ) from None
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--extent must be xmin,xmax,ymin,ymax (four finite numbers), "
                          f"got {extent!r}")
    xmin, xmax, ymin, ymax = vals
    if not (xmin < xmax and ymin < ymax):
        raise ConfigError(f"--extent needs xmin < xmax and ymin < ymax, got {extent!r}")
    return vals  # type: ignore[return-value]


def parse_extent(text: str) -> tuple[float, float, float, float]:
    """'xmin,xmax,ymin,ymax' -> a checked tuple (ConfigError naming --extent otherwise)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 4:
        raise ConfigError(f"--extent must be xmin,xmax,ymin,ymax (four numbers), got {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"--extent must be xmin,xmax,ymin,ymax (four numbers), got {text!r}"
                          ) from None
    return check_extent(vals)


def parse_times(text: str) -> list[float]:
    """'1.0,2.5' -> [1.0, 2.5] (ConfigError naming --t otherwise)."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    try:
        times = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"--t must be a comma-separated list of times, got {text!r}") from None
    if not times or not all(math.isfinite(t) for t in times):
        raise ConfigError(f"--t must be a comma-separated list of finite times, got {text!r}")
    return times


# --- the run folder --------------------------------------------------------------------------


@dataclass
class RunInfo:
    """What a run folder offers for figures: snapshot files and times, config, trajectory."""

    run_dir: Path
    files: list[Path]
    times: np.ndarray
    config: dict[str, Any] = field(default_factory=dict)
    trajectory: dict[str, np.ndarray] | None = None

    @classmethod
    def load(cls, run_dir: str | os.PathLike, require_snapshots: bool = True) -> RunInfo:
        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise ConfigError(f"run directory {str(run_dir)!r} does not exist")
        files, times = snapshot_times(run_dir)
        if require_snapshots and not files:
            raise ConfigError(
                f"no snapshots in {snapshot_dir(run_dir)}: run with [output] snapshot_every > 0"
            )
        cfg: dict[str, Any] = {}
        cfg_path = run_dir / "config.toml"
        if cfg_path.is_file():
            cfg = read_toml(cfg_path)
        return cls(run_dir, files, times, cfg, read_trajectory(run_dir / "trajectory.csv"))

    @property
    def gait_kind(self) -> str:
        return str(self.config.get("gait", {}).get("kind", "forward"))

    @property
    def seeking(self) -> bool:
        return self.gait_kind in SEEKING_KINDS

    @property
    def arch(self) -> str:
        return str(self.config.get("run", {}).get("arch", "cpu"))

    def signal_field(self):
        """The run's J field (``make_field(cfg['field'], strict=False)``), None if not seeking
        or if it cannot be rebuilt (a warning is printed)."""
        if not self.seeking or "field" not in self.config:
            return None
        from ..steering.fields import make_field

        try:
            return make_field(self.config["field"], strict=False)
        except ValueError as exc:
            print(f"taichi-fish: warning: no J panel, cannot rebuild the field: {exc}",
                  file=sys.stderr)
            return None

    def signal_field_at(self, sig, t: float):
        """The field J the run read at time ``t``: ``sig`` (:meth:`signal_field`) for a static
        source, else its ``[mission]``'s (steering.missions): the moving source where it was
        at ``t``, the waypoint active at ``t`` (the trajectory's ``waypoint`` column)."""
        kind = self.config.get("mission", {}).get("kind", "static")
        if sig is None or kind == "static":
            return sig
        from ..steering.missions import make_mission

        try:
            mission = make_mission(self.config["mission"], sig)
        except (KeyError, ValueError):
            return sig
        tr = self.trajectory
        if mission is not None and tr is not None and "waypoint" in tr and len(tr["t"]):
            i = max(int(np.searchsorted(tr["t"], t, side="right")) - 1, 0)
            mission.restore({"reached": int(tr["waypoint"][i])})
        return sig if mission is None else mission.field_at(t)

    def select(self, times: Sequence[float]) -> list[Path]:
        """Snapshot files nearest ``times``; ConfigError for a time outside the run."""
        t = self.times
        lo, hi = float(t.min()), float(t.max())
        tol = 0.5 * float(np.median(np.diff(np.sort(t)))) if t.size > 1 else 0.0
        tol = max(tol, 1e-9 * max(1.0, abs(hi)))
        out = []
        for ti in times:
            if not (lo - tol <= ti <= hi + tol):
                raise ConfigError(f"--t {ti:g} is outside the run's snapshots "
                                  f"(t from {lo:g} to {hi:g}, {t.size} snapshots)")
            out.append(self.files[int(np.argmin(np.abs(t - ti)))])
        return out


def read_toml(path: Path) -> dict[str, Any]:
    """A run's ``config.toml``; BadFileError naming it if it is not UTF-8 TOML."""
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BadFileError(path, f"is not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise BadFileError(path, f"is not valid TOML: {exc}") from None


def read_trajectory(path: str | os.PathLike) -> dict[str, np.ndarray] | None:
    """Columns of a ``trajectory.csv`` (header line of names), or None if absent/unreadable."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with open(path) as f:
            names = [n.strip() for n in f.readline().split(",")]
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError):
        return None
    if data.shape[1] != len(names):
        return None
    return {n: data[:, i] for i, n in enumerate(names)}


# --- geometry of a panel ---------------------------------------------------------------------


def body_centroid(snap: Snapshot) -> complex:
    """World position of the foil's centroid z0 + e^{i theta} z_cm (MODEL.md section 2)."""
    sh = Shape(snap.zeta_y, snap.r_c, snap.mu)
    return snap.z0 + np.exp(1j * snap.theta) * sh.z_cm


def auto_extent(snap: Snapshot, aspect: float = 1.0, view: float | None = None
                ) -> tuple[float, float, float, float]:
    """A box following the body: half-width ``view`` (default 6 r_c) around the centroid, set
    back by a quarter of it against the heading (the wake trails), ``aspect`` = width/height."""
    half = 6.0 * snap.r_c if view is None else float(view)
    c = body_centroid(snap) - 0.25 * half * np.exp(1j * snap.theta)
    hx, hy = (half, half / aspect) if aspect >= 1.0 else (half * aspect, half)
    return (c.real - hx, c.real + hx, c.imag - hy, c.imag + hy)


def pixel_centres(extent: Sequence[float], nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centred grid coordinates: imshow(..., extent=extent, origin='lower') puts psi[j, i]
    exactly at (x[i], y[j])."""
    xmin, xmax, ymin, ymax = extent
    x = xmin + (np.arange(nx) + 0.5) * (xmax - xmin) / nx
    y = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
    return x, y


def grid_shape(extent: Sequence[float], nx: int, ny: int | None) -> tuple[int, int]:
    if ny is None:
        xmin, xmax, ymin, ymax = extent
        ny = max(1, int(round(nx * (ymax - ymin) / (xmax - xmin))))
    return nx, ny


def robust_vmax(psi: np.ndarray, q: float = 99.0) -> float:
    """The q-th percentile of |psi| over the fluid pixels (a positive number)."""
    a = np.abs(psi[np.isfinite(psi)])
    v = float(np.percentile(a, q)) if a.size else 0.0
    return v if v > 0 else 1.0


def psi_on_grid(snap: Snapshot, extent: Sequence[float], nx: int, ny: int | None = None):
    """(x, y, psi) on the pixel centres of ``extent`` (Taichi kernel, NaN in the foil)."""
    from .stream import stream_function

    nx, ny = grid_shape(extent, nx, ny)
    x, y = pixel_centres(extent, nx, ny)
    return x, y, stream_function(snap, x, y)


def field_extent(info: RunInfo | None, snaps: Sequence[Snapshot], sig,
                 aspect: float = 1.0, boxes: Sequence[Sequence[float]] = ()
                 ) -> tuple[float, float, float, float]:
    """A box holding the whole path, the snapshots' bodies, the target and ``boxes``
    (extents to show in full), padded, with width/height = ``aspect``."""
    pts = [s.z0 for s in snaps]
    for b in boxes:
        pts.extend([complex(b[0], b[2]), complex(b[1], b[3])])
    if info is not None and info.trajectory is not None:
        tr = info.trajectory
        pts.extend((tr["x"] + 1j * tr["y"]).tolist())
    if getattr(sig, "target", None) is not None:
        pts.append(complex(sig.target))
    p = np.asarray(pts, dtype=np.complex128)
    r_c = snaps[0].r_c if snaps else 1.0
    xmin, xmax, ymin, ymax = p.real.min(), p.real.max(), p.imag.min(), p.imag.max()
    pad = max(4.0 * r_c, 0.1 * max(xmax - xmin, ymax - ymin))
    xmin, xmax, ymin, ymax = xmin - pad, xmax + pad, ymin - pad, ymax + pad
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    w, h = xmax - xmin, ymax - ymin
    if w / h < aspect:
        w = h * aspect
    else:
        h = w / aspect
    return (cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2)


# --- drawing -----------------------------------------------------------------------------------


def _path_until(info: RunInfo | None, t: float) -> np.ndarray | None:
    if info is None or info.trajectory is None or "t" not in info.trajectory:
        return None
    tr = info.trajectory
    keep = tr["t"] <= t + 1e-9
    return tr["x"][keep] + 1j * tr["y"][keep]


def _draw_body(ax, snap: Snapshot) -> None:
    draw_foil(ax, foil_outline(snap.z0.real, snap.z0.imag, snap.theta, snap.zeta_y,
                               snap.r_c, snap.mu, 240), facecolor="0.35", zorder=3)


def _draw_vortices(ax, snap: Snapshot, extent: Sequence[float], size: float = 10.0) -> None:
    Z, g = snap.Z, snap.gamma
    xmin, xmax, ymin, ymax = extent
    vis = (Z.real >= xmin) & (Z.real <= xmax) & (Z.imag >= ymin) & (Z.imag <= ymax)
    ccw = vis & (g < 0)
    cw = vis & (g >= 0)
    ax.scatter(Z.real[ccw], Z.imag[ccw], marker="x", s=size, lw=0.6, c="k", zorder=4,
               label="vortex, counter-clockwise")
    ax.scatter(Z.real[cw], Z.imag[cw], marker="o", s=size, lw=0.6, facecolors="none",
               edgecolors="k", zorder=4, label="vortex, clockwise")


def draw_psi_panel(ax, snap: Snapshot, psi: np.ndarray, extent: Sequence[float], vmax: float,
                   info: RunInfo | None = None, cmap: str = "RdBu_r", colorbar: bool = True):
    """Paper Fig. 3 / Figs. 4-6 (a): psi colour field, foil, vortices, path; returns the image."""
    cm = plt.get_cmap(cmap).with_extremes(bad="0.35")
    im = ax.imshow(psi, origin="lower", extent=tuple(extent), cmap=cm, vmin=-vmax, vmax=vmax,
                   interpolation="nearest", aspect="equal")
    path = _path_until(info, snap.t)
    if path is not None and path.size:
        ax.plot(path.real, path.imag, "k-", lw=0.8, zorder=3)
    _draw_vortices(ax, snap, extent)
    _draw_body(ax, snap)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"stream function psi, t = {snap.t:.3f}, N = {snap.n_vortices}", fontsize=9)
    if colorbar:
        ax.figure.colorbar(im, ax=ax, shrink=0.85, label="psi")
    return im


def draw_field_panel(ax, snap: Snapshot, sig, extent: Sequence[float], info: RunInfo | None,
                     n: int = 300, psi_box: Sequence[float] | None = None) -> None:
    """Figs. 4-6 (b): J (darker = higher), target or path curve, the path and the foil."""
    x, y = pixel_centres(extent, n, n)
    X, Y = np.meshgrid(x, y)
    J = np.asarray(sig(X, Y), dtype=np.float64)
    ax.imshow(J, origin="lower", extent=tuple(extent), cmap="Greys", aspect="equal",
              interpolation="bilinear")
    from ..steering.fields import PathField

    if isinstance(sig, PathField):
        yy = np.linspace(extent[2], extent[3], 400)
        ax.plot(sig.path_curve(yy), yy, "--", color="tab:orange", lw=1.2, label="path x = P(y)")
    if getattr(sig, "target", None) is not None:
        ax.plot(sig.target.real, sig.target.imag, "*", ms=12, color="tab:orange",
                markeredgecolor="k", label="target", zorder=5)
    path = _path_until(info, snap.t)
    if path is not None and path.size:
        ax.plot(path.real, path.imag, "-", color="tab:blue", lw=1.0, zorder=3)
    _draw_body(ax, snap)
    if psi_box is not None:
        x0, x1, y0, y1 = psi_box
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], ":", color="tab:red", lw=0.8)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"signal J (darker = higher), t = {snap.t:.3f}", fontsize=9)


@dataclass
class _Layout:
    rows: int
    cols: int
    width: int
    height: int
    panel_aspect: float


def _layout(rows: int, cols: int, opts: RenderOptions) -> _Layout:
    w = opts.width if opts.width is not None else PANEL_WIDTH * cols
    h = opts.height if opts.height is not None else PANEL_HEIGHT * rows
    # the colour bar and labels take about a fifth of a psi panel's width
    aspect = (w / cols) * 0.8 / (h / rows)
    return _Layout(rows, cols, w, h, max(0.2, min(5.0, aspect)))


def _new_figure(lay: _Layout, dpi: int):
    # a hair over the exact size so float rounding never loses the last pixel
    fig = plt.figure(figsize=((lay.width + 1e-3) / dpi, (lay.height + 1e-3) / dpi), dpi=dpi,
                     layout="constrained")
    axes = fig.subplots(lay.rows, lay.cols, squeeze=False)
    return fig, axes


def _draw_rows(fig, axes, snaps: Sequence[Snapshot], info: RunInfo | None, sig,
               opts: RenderOptions, lay: _Layout, vmax: float | None,
               psis: Sequence[tuple] | None = None, fext=None) -> None:
    for r, snap in enumerate(snaps):
        if psis is not None:
            ext, psi = psis[r]
        else:
            ext = opts.extent or auto_extent(snap, lay.panel_aspect, opts.view)
            _, _, psi = psi_on_grid(snap, ext, opts.nx, opts.ny)
        v = vmax if vmax is not None else robust_vmax(psi)
        draw_psi_panel(axes[r][0], snap, psi, ext, v, info, opts.cmap)
        if sig is not None and lay.cols > 1:
            sig_t = sig if info is None else info.signal_field_at(sig, snap.t)  # a mission's target moves
            fe = fext or field_extent(info, [snap], sig_t, lay.panel_aspect / 0.8, [ext])
            draw_field_panel(axes[r][1], snap, sig_t, fe, info, opts.field_n, ext)


def _check_out(out: str | os.PathLike, allowed: Sequence[str] | None = None) -> Path:
    out = Path(out)
    ext = out.suffix.lower().lstrip(".")
    if allowed is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        allowed = sorted(FigureCanvasAgg.get_supported_filetypes())
    if ext not in allowed:
        raise ConfigError(f"--out {str(out)!r}: the file name must end in one of "
                          + ", ".join("." + a for a in allowed))
    if out.exists() and out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a directory; give a file name")
    return out


def render_snapshots(snaps: Sequence[Snapshot], out: str | os.PathLike,
                     info: RunInfo | None = None, opts: RenderOptions | None = None,
                     field_panel: bool | None = None) -> Path:
    """Write one image with a row of panels per snapshot (psi; J too for seeking runs).

    The image is exactly ``opts.width`` x ``opts.height`` pixels (raster formats) and is
    written atomically. ``field_panel`` defaults to whether ``info`` is a seeking run.
    """
    opts = opts or RenderOptions()
    opts.check()
    if not snaps:
        raise ConfigError("nothing to render: no snapshots given")
    out = _check_out(out)
    sig = info.signal_field() if (info is not None and field_panel is not False) else None
    lay = _layout(len(snaps), 2 if sig is not None else 1, opts)
    fig, axes = _new_figure(lay, opts.dpi)
    try:
        _draw_rows(fig, axes, snaps, info, sig, opts, lay, opts.vmax)
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=opts.dpi, format=out.suffix.lstrip(".").lower())
    finally:
        plt.close(fig)
    return out


def render_run(run_dir: str | os.PathLike, out: str | os.PathLike,
               times: Sequence[float] | None = None, opts: RenderOptions | None = None) -> Path:
    """``taichi-fish render``: the snapshots nearest ``times`` (default: the last one)."""
    opts = opts or RenderOptions()
    opts.check()
    info = RunInfo.load(run_dir)
    files = info.select(times) if times else [info.files[int(np.argmax(info.times))]]
    return render_snapshots([Snapshot.load(p) for p in files], out, info, opts)


# --- animation -------------------------------------------------------------------------------

ANIMATION_FORMATS = ("gif", "mp4")


def _writer(out: Path, fps: float, dpi: int):
    from matplotlib import animation

    if out.suffix.lower() == ".gif":

        class _QuantizedPillow(animation.PillowWriter):
            """PillowWriter keeping each frame as a 256-colour image (4x less memory)."""

            def grab_frame(self, **kw):
                super().grab_frame(**kw)
                frames = getattr(self, "_frames", None)
                if frames:
                    frames[-1] = frames[-1].convert("RGB").quantize(256)

        return _QuantizedPillow(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ConfigError("--out .mp4 needs ffmpeg: pip install imageio-ffmpeg "
                          "(or write a .gif)") from None
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264",
                                  extra_args=["-pix_fmt", "yuv420p"])


def animate_run(run_dir: str | os.PathLike, out: str | os.PathLike,
                opts: RenderOptions | None = None, fps: float = 15.0, every: int = 1,
                progress: bool = True) -> Path:
    """``taichi-fish animate``: every ``every``-th snapshot as a frame of a GIF or MP4.

    The colour limit is fixed for the whole animation (``opts.vmax``, else the largest robust
    limit over up to 5 evenly spaced frames); the psi box follows the body unless
    ``opts.extent`` is set, the J panel (seeking runs) shows the whole run. Written atomically.
    """
    opts = opts or RenderOptions()
    opts.check()
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be a positive number, got {fps!r}")
    _positive_int("--every", every)
    out = _check_out(out, ANIMATION_FORMATS)
    info = RunInfo.load(run_dir)
    order = np.argsort(info.times, kind="stable")[::every]
    files = [info.files[i] for i in order]
    sig = info.signal_field()
    lay = _layout(1, 2 if sig is not None else 1, opts)
    if lay.width % 2 or lay.height % 2:
        if out.suffix.lower() == ".mp4":  # yuv420p needs even sizes
            lay.width += lay.width % 2
            lay.height += lay.height % 2
    writer = _writer(out, fps, opts.dpi)

    def frame_psi(snap: Snapshot):
        ext = opts.extent or auto_extent(snap, lay.panel_aspect, opts.view)
        return ext, psi_on_grid(snap, ext, opts.nx, opts.ny)[2]

    vmax = opts.vmax
    if vmax is None:
        idx = np.unique(np.linspace(0, len(files) - 1, min(5, len(files))).round().astype(int))
        vmax = max(robust_vmax(frame_psi(Snapshot.load(files[i]))[1]) for i in idx)
    fext = None
    if sig is not None:
        fext = field_extent(info, [Snapshot.load(files[0]), Snapshot.load(files[-1])], sig,
                            lay.panel_aspect / 0.8)
    bar = None
    if progress:
        from ..base.progress import ProgressBar

        bar = ProgressBar(len(files), label="frame", unit="frames/s")
    fig = plt.figure(figsize=((lay.width + 1e-3) / opts.dpi, (lay.height + 1e-3) / opts.dpi),
                     dpi=opts.dpi, layout="constrained")
    try:
        with atomic_path(out) as tmp:
            with writer.saving(fig, str(tmp), opts.dpi):
                for k, path in enumerate(files):
                    snap = Snapshot.load(path)
                    fig.clear()
                    axes = fig.subplots(1, lay.cols, squeeze=False)
                    _draw_rows(fig, axes, [snap], info, sig, opts, lay, vmax,
                               psis=[frame_psi(snap)], fext=fext)
                    writer.grab_frame()
                    if bar is not None:
                        bar.update(k + 1, snap.n_vortices, k + 1, force=k + 1 == len(files))
    finally:
        plt.close(fig)
        if bar is not None:
            bar.close()
    return out


# --- CLI -------------------------------------------------------------------------------------


def _options_from_args(args: argparse.Namespace) -> RenderOptions:
    return RenderOptions(
        nx=args.nx, ny=args.ny,
        extent=parse_extent(args.extent) if args.extent is not None else None,
        vmax=args.vmax, view=args.view, width=args.width, height=args.height, dpi=args.dpi,
    )


def _init_backend(args: argparse.Namespace) -> None:
    from ..base import backend

    info_arch = args.arch
    if info_arch is None:
        cfg_path = Path(args.dir) / "config.toml"
        info_arch = "cpu"
        if cfg_path.is_file():
            info_arch = str(read_toml(cfg_path).get("run", {}).get("arch", "cpu"))
    try:
        backend.init(info_arch)
    except ValueError as exc:
        raise ConfigError(f"--arch: {exc}") from None


def cmd_render(args: argparse.Namespace) -> int:
    """Handler of ``taichi-fish render``."""
    opts = _options_from_args(args)
    opts.check()
    times = parse_times(args.t) if args.t is not None else None
    RunInfo.load(args.dir)  # validates DIR and that it has snapshots before Taichi starts
    out = args.out if args.out is not None else str(Path(args.dir) / "psi.png")
    _init_backend(args)
    path = render_run(args.dir, out, times, opts)
    print(f"wrote {path}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Handler of ``taichi-fish animate``."""
    opts = _options_from_args(args)
    opts.check()
    _check_out(args.out, ANIMATION_FORMATS)
    RunInfo.load(args.dir)
    _init_backend(args)
    path = animate_run(args.dir, args.out, opts, fps=args.fps, every=args.every,
                       progress=not args.quiet)
    print(f"wrote {path}")
    return 0


def _common_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="run directory (holding snapshots/, config.toml, trajectory.csv)")
    p.add_argument("--nx", type=int, default=400, help="psi grid columns (default 400)")
    p.add_argument("--ny", type=int, default=None,
                   help="psi grid rows (default: square pixels for the extent)")
    p.add_argument("--extent", default=None, metavar="XMIN,XMAX,YMIN,YMAX",
                   help="fixed world box of the psi panel (default: follows the body)")
    p.add_argument("--view", type=float, default=None,
                   help="half-width of the body-following box (default 6 r_c)")
    p.add_argument("--vmax", type=float, default=None,
                   help="colour limit: psi in [-vmax, vmax] (default: 99th percentile of |psi|)")
    p.add_argument("--width", type=int, default=None,
                   help=f"image width in pixels (default {PANEL_WIDTH} per panel column)")
    p.add_argument("--height", type=int, default=None,
                   help=f"image height in pixels (default {PANEL_HEIGHT} per row)")
    p.add_argument("--dpi", type=int, default=100, help="dots per inch (text size; default 100)")
    p.add_argument("--arch", default=None,
                   help="Taichi arch (default: the run's [run] arch, else cpu)")


def add_render_commands(subparsers: Any) -> None:
    """Register ``render`` and ``animate`` on the CLI's subparsers (``taichi-fish ...``)."""
    r = subparsers.add_parser(
        "render", help="draw psi (and J for seeking runs) at chosen times",
        description="Draw the stream function psi of the snapshots nearest the given times "
                    "(paper Figs. 3-6): ONE image with one row of panels per time; seeking "
                    "runs get a second column with the signal field J.",
    )
    _common_options(r)
    r.add_argument("--t", default=None, metavar="T1,T2,...",
                   help="times to draw, comma-separated (default: the last snapshot)")
    r.add_argument("--out", default=None, help="image file (default DIR/psi.png)")
    r.set_defaults(func=cmd_render)

    a = subparsers.add_parser(
        "animate", help="animate psi over a run (GIF, or MP4 with imageio-ffmpeg)",
        description="Animate the stream function over every snapshot of a run. .gif is "
                    "written with Pillow; .mp4 needs `pip install imageio-ffmpeg`.",
    )
    _common_options(a)
    a.add_argument("--out", required=True, help="animation file, .gif or .mp4")
    a.add_argument("--fps", type=float, default=15.0, help="frames per second (default 15)")
    a.add_argument("--every", type=int, default=1, help="use every K-th snapshot (default 1)")
    a.add_argument("--quiet", action="store_true", help="no progress bar")
    a.set_defaults(func=cmd_animate)


__all__ = [
    "RenderOptions", "RunInfo", "add_render_commands", "animate_run", "auto_extent",
    "draw_field_panel", "draw_psi_panel", "parse_extent", "parse_times", "psi_on_grid",
    "render_run", "render_snapshots",
]
