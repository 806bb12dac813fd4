"""The two-stage controller of the paper, one Drake block per module."""
