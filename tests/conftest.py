"""Shared fixtures: real SUMO scenes, study data and synthetic NGSIM files (see each module)."""

pytest_plugins = ["env_fixtures", "ngsim_fixtures", "preprocessing_fixtures"]
