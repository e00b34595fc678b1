"""Where the project keeps things: the checkout's root, its configs and reports, the user's cache.

Every other module takes these locations from here, so that a move of a folder is a one-line change.
"""

from __future__ import annotations

from pathlib import Path

#: the checkout (or install) root: the folder that holds ``configs/`` and ``reports/``
PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: YAML configuration, one folder per kind (bodies, envs, train, benchmark, campaigns, marker)
CONFIG_DIR = PROJECT_ROOT / "configs"
#: committed reports (paper reproduction, benchmark, campaigns)
REPORTS_DIR = PROJECT_ROOT / "reports"
