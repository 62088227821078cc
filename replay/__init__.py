"""sensorimotor.replay."""
