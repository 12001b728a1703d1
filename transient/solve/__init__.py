"""Layer 4, the solvers: steady states (complete and partial shearing, the paper's own
finite-difference scheme), the implicit time steppers registered with py-pde, and the
trackers that watch a run. A new solver goes here.
"""
