"""The paper's physical constants, defined once (Li, Žefran, Paprotny; Sec. II and V).

Every default of the simulator, the planners, the analysis and the benchmarks that stands for one
of these numbers imports it from here.  Length unit: 1 [length unit] = 400 µm.
"""

from __future__ import annotations

U_MAX = 3.5
"""Largest input u of one step [length units] (the paper's bound on u_k in eq. 8)."""

TURNING_RADIUS = 0.05
"""Turning radius r of eq. (2) [length units / rad]: a non-member turns by u / r per step."""

FOOTPRINT_RADIUS = 0.3
"""Radius of the robot's footprint disc around its pivot [length units] (0.3 = 120 µm, the
MicroStressBot body length, so the disc covers the body at every heading)."""
