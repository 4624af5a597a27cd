"""Frames and scale: rigid transforms named by their frames, pixel -> map calibration, coordinate limits."""
