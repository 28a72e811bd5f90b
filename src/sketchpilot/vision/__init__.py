"""Vision: trackers that follow a user-selected object in the camera frames."""
