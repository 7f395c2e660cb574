"""The launcher's library: what ROS `launch` would do for fjedr-experiment, without argparse.

- `plan`: the runs of an experiment as typed records (their parameter files, validated once, and
  the node processes they need);
- `processes`: starting, watching and stopping node processes;
- `supervisor`: the launcher's own ROS node (waits for the graph, starts the plant, follows the
  indexes);
- `experiment`: `run_experiments(options, out_dir)`, every run in turn.
"""
