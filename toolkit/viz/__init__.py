"""Viewers: Rerun recordings of episodes."""
