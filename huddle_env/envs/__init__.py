"""The environments: parallel, AEC, focal, vector; observations and policies."""
