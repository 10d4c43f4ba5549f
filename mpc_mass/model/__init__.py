"""The robot: registry, symbolic and numeric dynamics, reflected mass, capsule geometry, the oracle."""
