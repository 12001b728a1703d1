"""Layer 2, the discretisation: the finite-volume operator in the mass coordinate and its pieces.

``layout`` (index layout of the parameter and diagnostics arrays), ``normal_stress`` (ν from
σ_yy, the load at a given height), ``coulomb`` (smoothed Coulomb signs), ``walls``
(Johnson–Jackson wall conditions), ``sources`` (cell integrals of the PT sources),
``operator`` (the rates of every cell), ``inertial`` (the rates with vertical inertia, on a
staggered grid, sharing the operator's fluxes), ``jacobian`` (its finite-difference Jacobians),
``parameters`` (the parameter vector from a material and physics switches).
A new wall law goes into ``walls``; a new term of the balances into ``operator``.
"""
