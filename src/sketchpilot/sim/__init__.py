"""The built-in simulator: MuJoCo physics and rendering in a child process."""
