"""proact.experiments."""
