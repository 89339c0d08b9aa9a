"""Scene overrides the benchmarks share."""

#: the article's rule alone (relocation off): the model the benchmarks that pin it were measured on, so a rerun
#: reproduces their committed results now that relocation is the scene default
RULE_ALONE = {"relocation_drive": 0.0}
