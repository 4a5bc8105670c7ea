"""The SUMO I-80 driving environment."""
