"""Baseline policies with the SB3 ``predict`` interface: the paper's analytic controllers."""
