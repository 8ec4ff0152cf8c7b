"""Layer 1, vortex sums: direct and fast (FMM) Cauchy and log-potential sums (``summation``, the
host quadtree in ``tree``; kernels in ``taichi_fish.kernels.cauchy`` / ``treecode``) and far-wake
merging (``wake_management``); the counts of the pair terms they evaluate (``pair_terms``).

May import: ``base`` and ``taichi_fish.kernels``. Knows nothing of the foil.
"""
