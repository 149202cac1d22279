"""Line-of-sight guidance with PID surge and heading control: a non-cooperative baseline.

Each vessel follows its own path alone (no messages to neighbours), so a fleet run with it
shows what the paper's coordination of the path parameters adds.
"""
