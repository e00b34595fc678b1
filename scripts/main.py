"""The main job (`make demo`): train PPO and write reports/benchmark.md (see agents/main.py)."""

import sys

from agents.main import main

if __name__ == "__main__":
    sys.exit(main())
