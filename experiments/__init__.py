"""sensorimotor.experiments."""
