"""Figures of episode logs and the shared matplotlib style."""
