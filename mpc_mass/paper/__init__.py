"""The reproduction write-up: results.md, its parts (moving, sweeps, latency) and figures."""
