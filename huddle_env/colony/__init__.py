"""The penguins: SPH perception, the body law, thermal exposure, placement and relocation."""
