"""Layer 5, files: scenes (TOML in), netCDF results (CF out, and read back for restarts),
figures. A new output variable is declared by the model that computes it; this layer
writes whatever the model records.
"""
