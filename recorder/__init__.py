"""sensorimotor.recorder."""
