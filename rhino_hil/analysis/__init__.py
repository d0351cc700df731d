"""Chapter 3 and 4 of the thesis as a tool: claims recomputed, the robustness test, the stability map.

- :mod:`.thesis`: every quantitative claim, printed value beside recomputation.
- :mod:`.robustness`: the singular value test (curves A, B, C, eq. 3-27), vectorised.
- :mod:`.sampled`: exact stability of the linearised sampled-data loop (period, latency).
- :mod:`.stability`: the Fig. 4-9 map and how conservative each test is.
- :mod:`.lockstep`: the same map measured on the virtual Rhino in lockstep.
- :mod:`.plots`: figures in the manner of the thesis's; :mod:`.cli`: ``rhino-hil analyze``.

Submodules are imported on use (python-control and matplotlib are slow to import).
"""

from __future__ import annotations

from rhino_hil.analysis.robustness import AnalysisError

__all__ = ["AnalysisError"]
