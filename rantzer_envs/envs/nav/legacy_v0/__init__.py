"""RantzerNav-v0, frozen: its single and batched env, kernels and random draws, which version 1 code never imports."""
