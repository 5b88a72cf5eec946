"""proact.control."""
