"""numba compilation settings shared by every compiled kernel of the package.

``cache=True`` writes machine code to the cache directory chosen in ``transient/__init__``
(keyed on the package sources, so an edit never loads stale code); ``error_model="numpy"``
makes a division by zero return inf/nan instead of raising inside compiled loops, which the
callers test for.
"""

import numba as nb

jit = nb.njit(cache=True, error_model="numpy")
