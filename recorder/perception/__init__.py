"""What the robot sees and where it looks: geometric vision and the gaze controller."""
