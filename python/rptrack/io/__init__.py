"""Readers of recordings and writers of trajectories."""
