"""sensorimotor.datasets."""
