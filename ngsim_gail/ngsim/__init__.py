"""Driver imitation on NGSIM I-80: expert extraction, training, evaluation against baselines."""
