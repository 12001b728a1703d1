"""Layer 6, experiment drivers: one scene run in time (``run``), staircases of driving
levels, the constant-volume iteration of partial shearing, load steps (``load_step``). Scripts in ``protocols/`` use
these; nothing below this layer imports them.
"""
