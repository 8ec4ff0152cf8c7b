"""Layer 5, running and files: the config schema (``config``), building and executing a run
(``runner``), its outputs (``result``; the streamed tables: ``outputs``), checkpoints and resume
(``checkpoint``) and the command line (``cli``).

May import every layer below; nothing below imports it.
"""
