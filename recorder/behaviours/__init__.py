"""The behaviours that drive a session (babbling, teaching, demonstration, exploration, trajectories),
and their registry."""
