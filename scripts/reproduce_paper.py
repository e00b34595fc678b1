#!/usr/bin/env python
"""Regenerate reports/paper/ (report.md, summary.json, figures) from the paper's parameters.

    .venv/bin/python scripts/reproduce_paper.py            # full report, a few minutes
    .venv/bin/python scripts/reproduce_paper.py --quick --out /tmp/paper   # seconds, reduced sizes
"""

import sys

from reproduction.report import main

if __name__ == "__main__":
    sys.exit(main())
