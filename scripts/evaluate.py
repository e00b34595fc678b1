"""Thin wrapper: `python scripts/evaluate.py ...` is `tmgym-evaluate ...` (see agents/evaluate.py)."""

import sys

from agents.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
