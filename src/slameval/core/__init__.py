"""The core layer: trajectories, rotations, timestamps, association, alignment, pose pairs,
statistics and errors. numpy arrays and plain dataclasses only: no files, no terminal."""
