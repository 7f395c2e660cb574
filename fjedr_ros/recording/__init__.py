"""What a run leaves: topic names and message conversions, the recorder's journal, and bags read
back (rosbags). No ROS import: the report and the batch tools read bags without a graph."""
