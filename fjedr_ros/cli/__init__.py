"""The commands, one module each, named after the command (fjedr-sim: sim.py, fjedr-bag-recover:
bag_recover.py, ...). Each is a thin parser over a typed library call; no command imports
another."""
