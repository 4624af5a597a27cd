"""Judging maps: localizing recordings, the paper's experiment, the gap by simulation, wall scores."""
