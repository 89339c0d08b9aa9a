"""Scene overrides the benchmarks share."""

#: the article's rule alone (relocation off)
RULE_ALONE = {"relocation_drive": 0.0}

#: the model and numerics the benchmarks that pin it were measured on: the article's rule alone on the fast
#: preset's Δ = 0.5 m, so a rerun reproduces their committed results now that relocation and
#: numerics="converged" (Δ = 0.25 m) are the scene defaults
RULE_ALONE_FAST = {**RULE_ALONE, "numerics": "fast"}
