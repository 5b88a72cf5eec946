"""proact.perception."""
