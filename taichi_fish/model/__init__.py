"""Layer 2, the physical model (MODEL.md sections 2-6): shape and conformal map (``shape``), basis
potentials and added mass (``basis``), the 3x3 momentum balance (``momentum``), one right-hand
side (``dynamics``), Kutta shedding (``shedding``), RK4 time stepping (``simulation``; the
wake's half of a step on kernel buffers in ``wake_stepper``, a locally refined step's far wake
in ``local_wake``, both on buffers that live where ``buffers`` says),
the loads (``loads``, each recorded row in one kernel launch by ``load_row``, the run's summary
in ``load_summary``) and the interface of what drives it (``inputs``: the pose and the gait
protocol).

May import: ``base``, ``vortex_sums``, ``taichi_fish.kernels``. Never steering, running, files or
pictures.
"""
