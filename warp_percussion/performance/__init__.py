"""Playing music: limb assignment (sticking), the velocity map and stroke planning, above the gestures
(docs/play.md)."""
