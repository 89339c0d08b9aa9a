"""Scene overrides the benchmarks share."""

#: the article's rule alone (relocation off)
RULE_ALONE = {"relocation_drive": 0.0}

#: the heat retention and exposure ring fitted on Δ = 0.5 m (docs/calibration.md), before the default moved to
#: Δ = 0.25 m and they were fitted again there
FAST_GRID_FIT = {"eddy_diffusivity": 5e-4, "exposure_offset": 1.0}

#: the model and numerics the benchmarks that pin it were measured on: the article's rule alone on the fast
#: preset's Δ = 0.5 m with the parameters fitted there, so a rerun reproduces their committed results
RULE_ALONE_FAST = {**RULE_ALONE, "numerics": "fast", **FAST_GRID_FIT}
