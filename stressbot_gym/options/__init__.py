"""The RL options of a StressBot env: wrappers, their arithmetic, the egocentric features, the live mask."""
