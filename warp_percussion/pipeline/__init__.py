"""Layer 5: scenarios and sweeps (validated TOML), the builders from a scenario to the simulator's
inputs, and the run: scenario → (character, drum, reference) → Model → simulator → RunResult."""
