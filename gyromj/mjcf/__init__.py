"""The MJCF scene files, shipped as package data of gyromj (this file only makes the folder importable)."""
