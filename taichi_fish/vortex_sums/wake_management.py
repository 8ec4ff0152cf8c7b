"""Far-wake merging: fewer vortices where they no longer matter (off by default).

Same-sign vortices that are far from the body (|zeta| > ``distance`` r_c in the circle plane)
and share a small grid cell are replaced by one vortex that keeps

* the total circulation: gamma_m = sum gamma_i, and
* the linear impulse exactly: gamma_m g(zeta_m) = sum gamma_i g(zeta_i), g(zeta) = zeta - r_c^2/conj
  zeta (MODEL.md section 4, P_v); g maps a ray onto itself, so zeta_m follows in closed form.

A group is merged only if a rigorous bound on the change of the circle-plane velocity w' on the
body |zeta| = r_c is below ``tolerance``. For targets t with |t - zeta_m| >= D and offsets
delta_i = zeta_i - zeta_m, |delta_i| < D:

    |sum_i gamma_i/(t - zeta_i) - gamma_m/(t - zeta_m)|
        <= |sum_i gamma_i delta_i| / D^2 + sum_i |gamma_i| |delta_i|^2 / (D^2 (D - |delta_i|))

and the same for the images (inside the circle, D = r_c - |image_m|). The angular impulse is not
conserved exactly (it changes by O(gamma delta^2)); the momentum solve absorbs that at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MergeReport:
    n_before: int
    n_after: int
    max_bound: float  # the largest velocity-error bound among the merges done


def _g(zeta: np.ndarray, r2: float) -> np.ndarray:
    return zeta - r2 / np.conj(zeta)


def _g_inverse(T: complex, r2: float) -> complex:
    """The zeta outside the circle with g(zeta) = T: same argument, rho - r2/rho = |T|."""
    m = abs(T)
    rho = 0.5 * (m + np.sqrt(m * m + 4.0 * r2))
    return rho * (T / m) if m > 0 else complex(np.sqrt(r2), 0.0)


def merge_bound(zeta: np.ndarray, gamma: np.ndarray, zeta_m: complex, r_c: float) -> float:
    """Bound on the change of w' on the body circle when ``zeta``/``gamma`` merge at ``zeta_m``."""
    r2 = r_c * r_c
    total = 0.0
    for pts, centre, D in (
        (zeta, zeta_m, abs(zeta_m) - r_c),
        (r2 / np.conj(zeta), r2 / np.conj(zeta_m), r_c - r2 / abs(zeta_m)),
    ):
        delta = pts - centre
        ad = np.abs(delta)
        if D <= 0 or ad.max() >= D:
            return np.inf
        total += abs(np.sum(gamma * delta)) / D**2
        total += float(np.sum(np.abs(gamma) * ad**2 / (D**2 * (D - ad))))
    return total


def merge_far_wake(zeta: np.ndarray, gamma: np.ndarray, r_c: float, distance: float,
                   tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, MergeReport]:
    """Merge groups of the far wake (circle-plane positions ``zeta``).

    Returns (zeta_new, gamma_new, keep_index, report): ``keep_index[i]`` is the index of the
    original vortex whose slot (and shedding time) the i-th output vortex keeps.
    """
    n = zeta.size
    r2 = r_c * r_c
    far = np.abs(zeta) > distance * r_c
    if far.sum() < 2:
        return zeta, gamma, np.arange(n), MergeReport(n, n, 0.0)
    # Cell size from the bound's leading term |gamma| h^2 / D^3 ~ tolerance at D = distance.
    gmax = float(np.abs(gamma[far]).max())
    h = max(np.sqrt(tolerance * (distance * r_c) ** 3 / max(gmax, 1e-300)), 1e-12)
    idx = np.nonzero(far)[0]
    cells = np.stack([np.floor(zeta[idx].real / h), np.floor(zeta[idx].imag / h),
                      np.sign(gamma[idx])], axis=1)
    _, group = np.unique(cells, axis=0, return_inverse=True)
    group = group.ravel()
    removed = np.zeros(n, bool)
    new_zeta = zeta.copy()
    new_gamma = gamma.copy()
    max_bound = 0.0
    order = np.argsort(group, kind="stable")
    bounds = np.flatnonzero(np.diff(group[order])) + 1
    for members in np.split(idx[order], bounds):
        if members.size < 2:
            continue
        g_i, z_i = gamma[members], zeta[members]
        g_m = g_i.sum()
        z_m = _g_inverse(np.sum(g_i * _g(z_i, r2)) / g_m, r2)
        b = merge_bound(z_i, g_i, z_m, r_c)
        if b < tolerance:
            keep = members[0]
            new_zeta[keep], new_gamma[keep] = z_m, g_m
            removed[members[1:]] = True
            max_bound = max(max_bound, b)
    keep_index = np.nonzero(~removed)[0]
    return (new_zeta[keep_index], new_gamma[keep_index], keep_index,
            MergeReport(n, keep_index.size, max_bound))
