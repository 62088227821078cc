"""The simulated world: robots' models composed from parts (Nao, PUMA, robot files), the compiled world,
transforms, URDF, IK."""
