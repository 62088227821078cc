"""sensorimotor.training."""
