"""NGSIM I-80 preprocessing: read, clean, report and export to SUMO."""
