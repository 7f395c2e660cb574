"""Each built-in node's parameters, declared once, a module a node; config.py builds their
NodeSpecs with the cross-field checks, and ExperimentConfig validates files with them."""
