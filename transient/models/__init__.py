"""Layer 3, the models: py-pde PDE classes built on the operator, all with one interface.

``base.ShearModel`` is the interface the solvers, trackers, output and drivers use;
``shear.GranularShearPDE`` (complete shearing), ``inertial.InertialShearPDE`` (complete
shearing with vertical inertia) and ``locked.LockedLayerPDE`` (a shear layer over a locked
layer, with the store of the locked material in ``bins``) implement it.
"""
