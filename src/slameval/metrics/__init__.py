"""The metrics layer: each metric is a function of matched trajectories that returns a typed
result (ape, rpe, kitti, rel), built on :mod:`slameval.core`."""
