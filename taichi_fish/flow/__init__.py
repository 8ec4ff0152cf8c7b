"""Layer 4, the flow field and pictures: psi = Im W on grids (``stream``), flow snapshots
(``snapshots``), stream-function figures and animations (``render``) and run figures
(``plotting``).

May import: ``base``, ``model``, ``steering`` (fields, for the J panel) and
``taichi_fish.kernels``. Never ``running``.
"""
