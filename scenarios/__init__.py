"""Bundled scenarios (TOML), reachable by name."""
