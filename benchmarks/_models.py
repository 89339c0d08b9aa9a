"""Scene overrides the benchmarks share."""

#: the article's rule alone (relocation off)
RULE_ALONE = {"relocation_drive": 0.0}

#: the heat retention and exposure ring of the fit on Δ = 0.5 m (docs/calibration.md); on the default Δ = 0.25 m
#: the ring is 1.5 m
FAST_GRID_FIT = {"eddy_diffusivity": 5e-4, "exposure_offset": 1.0}

#: the model and numerics the benchmarks that pin it were measured on: the article's rule alone on the fast
#: preset's Δ = 0.5 m with the parameters fitted there, so a rerun reproduces their committed results
RULE_ALONE_FAST = {**RULE_ALONE, "numerics": "fast", **FAST_GRID_FIT}
