"""The shared GAIL / WGAIL / WGAIL-GP learning core with a TRPO + GAE generator."""
