"""Traffic statistics from trajectories: virtual detectors (cross-sections) and the per-lane,
per-interval figures a loop detector station gives (:mod:`roadwatch.traffic.detectors`)."""
