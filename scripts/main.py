"""The main job (`make demo`, `make reports`): train PPO and write the benchmark report (see agents/main.py)."""

import sys

from agents.main import main

if __name__ == "__main__":
    sys.exit(main())
