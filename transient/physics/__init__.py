"""Layer 1, the physics: material parameters, constitutive closures, the yield law of locked
material, the physics switches of a scene and the driving histories u_L(t), N(t).

Nothing here knows about grids or solvers. A new closure or material law goes here.
"""
