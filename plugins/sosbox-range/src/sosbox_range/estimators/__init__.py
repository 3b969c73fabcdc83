"""Point-estimate baselines and the registry of estimation methods."""
