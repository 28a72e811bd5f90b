"""The NanoTrack v2 model files (Apache-2.0, see LICENSE and NOTICE here)."""
