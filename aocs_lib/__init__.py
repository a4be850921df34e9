"""aocs-workbench: attitude-control accuracy over uncertain parameters, and
rotation reconstruction from public telemetry.

Reproduces Drobysheva & Tkachev (2025, "P1") and Belokonov & Lomaka (2023,
"P2"); see ``docs/`` and the notebooks.
"""

__version__ = "0.1.0"
