"""Terminal speed, Strouhal number and cost of transport of the forward gait with drag on the body
(MODEL.md section 10, docs/drag.md), from the runs of a sweep (``scenarios/sweeps/drag_terminal.toml``).

For each run (``DIR/runs/*/`` with trajectory.csv and config.toml; or run directories given
one by one) the trajectory is cut into flapping cycles of period T = 2 pi / omega, and per cycle:

- U: the mean speed of the centroid, |X_cm(t + T) - X_cm(t)| / T;
- A: the peak-to-peak excursion of the trailing edge (z_te = 2 alpha in the body frame, MODEL.md
  section 2) across that cycle's swimming direction;
- St = f A / U with f = omega / 2 pi;
- the thrust coefficient C_T = T / (rho U^2 c / 2), chord c = 4 r_c, with T the cycle mean of
  the drag against the swimming direction (at terminal speed the mean thrust of the pressure
  balances it), and the reduced frequency f* = f c / U: the scaling of heaving and pitching
  foils (Floryan et al., JFM 2017) has C_T / St^2 linear in f*, which the table's last line fits;
- the mean power the swimmer spends, P + D: ``power`` (on the fluid, through the pressure) plus
  ``dissipation`` (against the drag), and the cost of transport (P + D) / U; over a cycle at
  terminal speed the body's kinetic energy comes back, so P + D is its whole expense.

The terminal values are those of the last ``--last`` cycles (default 5) of every run of a
(a, omega, drag) cell: the mean and the standard deviation over all those cycles of all the
cell's runs (its realizations: the starting headings). ``growth`` is the change of U per cycle
over those cycles relative to U (terminal: |growth| < TERMINAL_GROWTH, 1.5 %; the fit of C_T/St^2 uses
those cells only).

    python benchmarks/terminal_speed.py out/drag_terminal [--last 5] [--json FILE] [--png FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

COLUMNS = ("t", "x", "y", "theta", "zeta_y", "power", "dissipation", "drag_x", "drag_y")
#: A cell whose cycle-mean speed grows by less than this per cycle (relative) counts as terminal.
TERMINAL_GROWTH = 0.015
#: The chord of the foil in units of r_c (the length the coefficients refer to, docs/drag.md).
CHORD = 4.0


def read_run(run: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The resolved config and the trajectory columns of one run directory."""
    from taichi_fish.running import config

    cfg = config.load(run / "config.toml")
    data = np.genfromtxt(run / "trajectory.csv", delimiter=",", names=True)
    missing = [c for c in COLUMNS if c not in data.dtype.names]
    if missing:
        raise SystemExit(f"{run / 'trajectory.csv'} lacks {', '.join(missing)}: the study needs the "
                         "loads ([output] forces = true) and a [drag] coefficient > 0")
    return cfg, {c: np.asarray(data[c], dtype=float) for c in COLUMNS}


def cycles(cfg: dict, tr: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per whole flapping cycle: U, A, St and the mean power P + D (see the module docstring)."""
    r_c, mu = cfg["foil"]["r_c"], cfg["foil"]["mu"]
    omega = cfg["gait"]["omega"]
    period = 2 * math.pi / omega
    t, theta, zeta_y = tr["t"], tr["theta"], tr["zeta_y"]
    rot = np.exp(1j * theta)
    z0 = tr["x"] + 1j * tr["y"]
    c = np.sqrt(r_c**2 - zeta_y**2)  # MODEL.md section 2
    zeta_c = (1 - mu) / (1 + mu) * c + 1j * zeta_y
    alpha = -2 * mu / (1 + mu) * c
    z_cm = (zeta_c + mu**3 * np.conj(zeta_c)) / (1 - mu**2)
    X_cm, Z_te = z0 + rot * z_cm, z0 + rot * 2 * alpha
    spend = tr["power"] + tr["dissipation"]
    F_drag = tr["drag_x"] + 1j * tr["drag_y"]
    rho, chord = cfg["foil"]["fluid_density"], CHORD * r_c
    bounds = np.searchsorted(t, np.arange(0.0, t[-1] + 1e-12, period) - 1e-9)
    out: dict[str, list[float]] = defaultdict(list)
    for i0, i1 in zip(bounds[:-1], bounds[1:], strict=True):
        if i1 - i0 < 8:
            continue
        span = t[i1] - t[i0]
        step = X_cm[i1] - X_cm[i0]
        U = abs(step) / span
        across = np.imag(np.conj(step / abs(step)) * Z_te[i0:i1 + 1]) if U > 0 else np.zeros(1)
        A = float(across.max() - across.min())
        seg = slice(i0, i1 + 1)
        P = float(np.sum(0.5 * (spend[seg][1:] + spend[seg][:-1]) * np.diff(t[seg]))) / span
        out["U"].append(U)
        out["A"].append(A)
        out["St"].append(omega / (2 * math.pi) * A / U if U > 0 else math.inf)
        out["P"].append(P)
        out["COT"].append(P / U if U > 0 else math.inf)
        along = -np.real(np.conj(step / abs(step)) * F_drag[seg]) if U > 0 else np.zeros(2)
        T = float(np.sum(0.5 * (along[1:] + along[:-1]) * np.diff(t[seg]))) / span
        out["C_T"].append(T / (0.5 * rho * U**2 * chord) if U > 0 else math.nan)
        out["f_star"].append(omega / (2 * math.pi) * chord / U if U > 0 else math.nan)
    return {k: np.array(v) for k, v in out.items()}


def drag_level(cfg: dict) -> float:
    """The chord drag coefficient C_D = c_t / (rho c / 2) of a run, chord c = 4 r_c (the law of
    scenarios/forward_drag.toml: c_t = c_n = rho C_D c / 2)."""
    return cfg["drag"]["c_t"] / (0.5 * cfg["foil"]["fluid_density"] * 4.0 * cfg["foil"]["r_c"])


def table(runs: list[Path], last: int) -> list[dict]:
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for run in runs:
        cfg, tr = read_run(run)
        cyc = cycles(cfg, tr)
        key = (cfg["gait"]["a"], cfg["gait"]["omega"], round(drag_level(cfg), 6))
        cells[key].append(cyc)
    rows = []
    for (a, omega, C_D), runs_cyc in sorted(cells.items()):
        tail = {k: np.concatenate([c[k][-last:] for c in runs_cyc])
                for k in ("U", "A", "St", "COT", "C_T", "f_star")}
        growth = [np.polyfit(np.arange(min(last, c["U"].size)), c["U"][-last:], 1)[0] / c["U"][-last:].mean()
                  for c in runs_cyc if c["U"].size >= 2]
        rows.append({"a": a, "omega": omega, "C_D": C_D, "runs": len(runs_cyc),
                     "cycles": int(min(c["U"].size for c in runs_cyc)),
                     **{f"{k}_mean": float(v.mean()) for k, v in tail.items()},
                     **{f"{k}_std": float(v.std()) for k, v in tail.items()},
                     "growth_per_cycle": float(np.mean(growth)) if growth else math.nan,
                     "U_cycles": [c["U"].tolist() for c in runs_cyc]})
    return rows


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = sorted({r["C_D"] for r in rows})
    fig, axes = plt.subplots(1, len(levels), figsize=(4 * len(levels), 3.2), dpi=110, squeeze=False)
    for ax, C_D in zip(axes[0], levels, strict=True):
        for r in (r for r in rows if r["C_D"] == C_D):
            for j, U in enumerate(r["U_cycles"]):
                ax.plot(np.arange(1, len(U) + 1), U, "-", lw=0.8, color=f"C{rows.index(r) % 10}",
                        label=f"a = {r['a']:g}, omega = {r['omega']:g}" if j == 0 else None)
        ax.set_title(f"C_D = {C_D:g}")
        ax.set_xlabel("cycle")
        ax.set_ylabel("cycle-mean speed U")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dirs", nargs="+", help="a sweep's output directory, or run directories")
    p.add_argument("--last", type=int, default=5, help="cycles at the end that count (default 5)")
    p.add_argument("--json", default=None, help="write the table (and every cycle's U) here")
    p.add_argument("--png", default=None, help="draw the cycle-mean speeds here")
    args = p.parse_args(argv)
    if args.last < 2:
        p.error("--last must be >= 2")
    runs: list[Path] = []
    for d in map(Path, args.dirs):
        runs += sorted(r for r in (d / "runs").glob("*") if (r / "trajectory.csv").is_file()) \
            if (d / "runs").is_dir() else [d]
    if not runs:
        p.error("no runs found")
    rows = table(runs, args.last)
    print(f"terminal state over the last {args.last} cycles (mean +- std over cycles and runs)")
    print(f"{'a':>5} {'omega':>6} {'C_D':>6} {'runs':>4} {'cyc':>4} {'U':>14} {'A':>14} {'St':>14} "
          f"{'(P+D)/U':>14} {'growth/cyc':>10} {'C_T':>7} {'f*':>6} {'C_T/St^2':>8}")
    for r in rows:
        r["C_T_over_St2"] = r["C_T_mean"] / r["St_mean"] ** 2
        print(f"{r['a']:>5g} {r['omega']:>6g} {r['C_D']:>6g} {r['runs']:>4d} {r['cycles']:>4d} "
              + " ".join(f"{r[k + '_mean']:>7.3f} +-{r[k + '_std']:<5.3f}" for k in ("U", "A", "St", "COT"))
              + f" {100 * r['growth_per_cycle']:>9.2f}% {r['C_T_mean']:>7.4f} {r['f_star_mean']:>6.3f}"
              f" {r['C_T_over_St2']:>8.3f}")
    terminal = [r for r in rows if abs(r["growth_per_cycle"]) < TERMINAL_GROWTH]
    print(f"terminal cells (|growth| < {100 * TERMINAL_GROWTH:g} % per cycle): "
          f"{len(terminal)} of {len(rows)}")
    if len(terminal) >= 3:
        x = np.array([r["f_star_mean"] for r in terminal])
        y = np.array([r["C_T_over_St2"] for r in terminal])
        slope, icpt = np.polyfit(x, y, 1)
        print(f"fit over the terminal cells: C_T / St^2 = {icpt:.3f} + {slope:.4f} f*, "
              f"f* in [{x.min():.2f}, {x.max():.2f}]; C_T / St^2 = {y.mean():.3f} +- {y.std():.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    if args.png:
        plot(rows, Path(args.png))
    return 0


if __name__ == "__main__":
    sys.exit(main())
