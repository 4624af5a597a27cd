"""NDT scan matching as PCL computes it: numba kernels, settings and the matcher."""
