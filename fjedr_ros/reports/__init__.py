"""What a run or study says: Table 1, the figures, and the sweep, tuning and bounds reports, from
bags or the core's results."""
