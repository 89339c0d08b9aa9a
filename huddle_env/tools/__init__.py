"""What is not the runtime core: README generation, CLI plumbing, the sweep driver."""
