"""Figures of a run (matplotlib, Agg backend: works without a display)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.shape import Shape  # noqa: E402


def foil_outline(x: float, y: float, theta: float, zeta_y: float, r_c: float, mu: float,
                 n: int = 200) -> np.ndarray:
    """World-frame outline z0 + e^{i theta} F(r_c e^{i phi}) of the foil at one instant."""
    return complex(x, y) + np.exp(1j * theta) * Shape(zeta_y, r_c, mu).boundary(n)


def draw_foil(ax, outline: np.ndarray, **kw) -> None:
    kw.setdefault("facecolor", "0.35")
    kw.setdefault("edgecolor", "k")
    kw.setdefault("lw", 0.6)
    ax.fill(outline.real, outline.imag, **kw)


def draw_field(ax, field, x: np.ndarray, y: np.ndarray, n: int = 300) -> None:
    """The signal field J under a path (darker is higher), with its target or path curve."""
    pad = 3.0
    xs = [np.nanmin(x), np.nanmax(x)]
    ys = [np.nanmin(y), np.nanmax(y)]
    if field.target is not None:
        xs += [field.target.real]
        ys += [field.target.imag]
    x0, x1 = min(xs) - pad, max(xs) + pad
    y0, y1 = min(ys) - pad, max(ys) + pad
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    J = np.asarray(field(X, Y), dtype=float)
    ax.imshow(J, extent=(x0, x1, y0, y1), origin="lower", cmap="Greys", alpha=0.6,
              interpolation="bilinear")
    if field.target is not None:
        ax.plot(field.target.real, field.target.imag, "r*", ms=12, label="target")
    curve = getattr(field, "path_curve", None)
    if curve is not None:
        yy = np.linspace(y0, y1, 400)
        ax.plot(curve(yy), yy, "g--", lw=1.0, label="path")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def draw_mission(ax, mission, t: np.ndarray) -> None:
    """A mission's targets (steering.missions): the waypoints, numbered, or the moving source's
    track over the recorded times ``t``."""
    points = getattr(mission, "points", None)
    if points is not None:
        ax.plot([p.real for p in points], [p.imag for p in points], "r:o", ms=5, lw=0.8,
                label="waypoints")
        for k, p in enumerate(points):
            ax.annotate(str(k), (p.real, p.imag), textcoords="offset points", xytext=(4, 4),
                        fontsize=8, color="r")
    target_at = getattr(mission, "target_at", None)
    if target_at is not None and len(t):
        track = np.array([target_at(float(ti)) for ti in t])
        ax.plot(track.real, track.imag, "r--", lw=0.8, label="source track")


def plot_trajectory(result, path: str | os.PathLike, field=None, mission=None) -> None:
    """Body path with the foil drawn at a few instants and the final wake (x: gamma < 0,
    counter-clockwise; o: gamma > 0, clockwise; Gamma = -2 pi gamma); ``field`` under it and a
    ``mission``'s targets (:func:`draw_mission`) over it."""
    tr = result.trajectory
    cfg = result.config
    r_c, mu = cfg["foil"]["r_c"], cfg["foil"]["mu"]
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    if field is not None:
        draw_field(ax, field, tr["x"], tr["y"])
    if mission is not None:
        draw_mission(ax, mission, tr["t"])
    Z, g = result.wake_Z, result.wake_gamma
    if Z.size:
        ccw = g < 0
        ax.scatter(Z.real[ccw], Z.imag[ccw], marker="x", s=6, lw=0.5, c="tab:blue",
                   label="vortex, counter-clockwise")
        ax.scatter(Z.real[~ccw], Z.imag[~ccw], marker="o", s=6, facecolors="none", lw=0.5,
                   edgecolors="tab:red", label="vortex, clockwise")
    ax.plot(tr["x"], tr["y"], "k-", lw=1.0, label="body-frame origin")
    n_frames = int(cfg["output"].get("frames", 6))
    if n_frames and len(tr["t"]):
        for i in np.linspace(0, len(tr["t"]) - 1, n_frames).round().astype(int):
            draw_foil(ax, foil_outline(tr["x"][i], tr["y"][i], tr["theta"][i], tr["zeta_y"][i],
                                       r_c, mu))
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    g_cfg = cfg["gait"]
    ax.set_title(f"{g_cfg['kind']} gait, a = {g_cfg['a']}, omega = {g_cfg['omega']}"
                 f" - t = {tr['t'][-1]:.3g}, N = {Z.size}")
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)


def plot_forces(result, path: str | os.PathLike,
                t_range: tuple[float, float] | None = None) -> None:
    """Loads against time (model.loads): thrust (the fluid force along the heading e^{i theta}),
    lateral force (along i e^{i theta}), torque about the centroid (CCW positive) and power
    (body on fluid, positive when the swimmer spends energy); ``t_range`` limits the rows. With
    drag (MODEL.md section 10) its force, torque and dissipation D are drawn beside them."""
    tr = result.trajectory
    if t_range is not None:
        keep = (tr["t"] >= t_range[0]) & (tr["t"] <= t_range[1])
        tr = {k: v[keep] for k, v in tr.items()}
    t = tr["t"]
    along = (tr["Fx"] + 1j * tr["Fy"]) * np.exp(-1j * tr["theta"])
    panels = [(along.real, "thrust"), (along.imag, "lateral force"), (tr["torque"], "torque"),
              (tr["power"], "power")]
    fig, axes = plt.subplots(4, 1, figsize=(7, 7), dpi=110, sharex=True)
    drag = None
    if "drag_x" in tr:
        d_along = (tr["drag_x"] + 1j * tr["drag_y"]) * np.exp(-1j * tr["theta"])
        drag = [(d_along.real, "drag"), (d_along.imag, "drag"), (tr["drag_torque"], "drag"),
                (tr["dissipation"], "dissipation D")]
    for i, (ax, (y, label)) in enumerate(zip(axes, panels, strict=True)):
        ax.plot(t, y, "k-", lw=0.7, label="pressure" if drag is not None else None)
        if drag is not None:
            ax.plot(t, drag[i][0], "-", color="tab:red", lw=0.9, label=drag[i][1])
            ax.legend(loc="upper right", fontsize=7)
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel(label)
    axes[-1].set_xlabel("t")
    g = result.config["gait"]
    axes[0].set_title(f"loads from the surface pressure: {g['kind']} gait, a = {g['a']}, "
                      f"omega = {g['omega']}")
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)
