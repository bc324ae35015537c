"""``python cosim/sweep.py ...``: the sweep command (console script wmr-sweep).

Its code is the package cosim/sweeps/; this script only runs it.
"""
from cosim.sweeps import main

if __name__ == "__main__":
    raise SystemExit(main())
