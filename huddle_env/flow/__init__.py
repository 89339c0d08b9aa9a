"""The air: grid, boundaries, pressure, the wind and the air temperature."""
