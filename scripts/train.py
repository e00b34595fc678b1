"""Thin wrapper: `python scripts/train.py ...` is `tmgym-train ...` (see agents/train.py)."""

import sys

from agents.train import main

if __name__ == "__main__":
    sys.exit(main())
