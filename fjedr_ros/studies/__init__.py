"""Studies on the numerical core: the paper's experiment and its scenarios, sweeps on Dask, and
the replay a real-time run is judged against."""
