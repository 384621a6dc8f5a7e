"""The studies: fig8 (paper Fig. 8, the RIO's error model) and the two-link arm (thesis ch. 4-5), each
with its model and spec (``thesis_arm2dof.toml``, package data)."""
