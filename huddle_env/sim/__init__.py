"""The coupled simulation, its checkpoints and its recordings."""
