"""The cooperative path-following controller of the paper in /work/shared/paper, in numpy."""
