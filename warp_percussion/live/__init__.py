"""Live mode: the drummer stepped in real time, notes in, sound out (docs/live.md)."""
