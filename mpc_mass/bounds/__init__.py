"""Bounds on what any posture strategy can reach: the clairvoyant OCP, its files, its sweep scoring."""
