"""Counts of the pair terms that the vortex sums evaluate (``benchmarks/throughput.py`` sets a run's
wall time beside the lower bound that the machine's pair rate implies for them).

A pair term is one (target, source) term w_j / (t_i - s_j) of a Cauchy sum (MODEL.md section 5:
a vortex's velocity sums over the other vortices and all images, 2 N sources). The direct sums
count m targets x 2 N sources per evaluation, refined and near-set evaluations included; the fast
summation counts its near-field (P2P) terms and, apart, its far-field cell interactions (M2L,
(p + 1)^2 terms each).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass
class PairTerms:
    """Pair terms by kind: ``serial`` / ``parallel``: direct terms in serial resp. parallel kernel
    launches; ``near``: the fast summation's near-field terms; ``far``: its M2L cell pairs."""

    serial: int = 0
    parallel: int = 0
    near: int = 0
    far: int = 0

    def add(self, other: PairTerms) -> None:
        self.serial += other.serial
        self.parallel += other.parallel
        self.near += other.near
        self.far += other.far

    def copy(self) -> PairTerms:
        return PairTerms(self.serial, self.parallel, self.near, self.far)

    def since(self, before: PairTerms) -> PairTerms:
        """The counts added since the copy ``before``."""
        return PairTerms(self.serial - before.serial, self.parallel - before.parallel,
                         self.near - before.near, self.far - before.far)

    def as_dict(self) -> dict[str, int]:
        out = asdict(self)
        out["direct"] = self.serial + self.parallel
        return out


#: What ``vortex_sums.summation``'s sums add, in this process (a Dynamics with a fast
#: ``cauchy_sum`` takes the difference around each call).
COUNTS = PairTerms()
