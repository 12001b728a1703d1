"""transient: time-dependent simulation of sheared granular layers (Johnson & Jackson 1987).

SI units at every interface; angles in degrees.
"""

__version__ = "0.1.0"
