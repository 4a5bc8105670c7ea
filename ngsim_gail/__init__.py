"""ngsim-gail: driver imitation on NGSIM I-80 with GAIL, WGAIL and WGAIL-GP in SUMO."""

__version__ = "0.1.0"
