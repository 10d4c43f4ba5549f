"""One episode: scenario files, paths, the closed-loop simulator, logs, metrics, the column registry."""
