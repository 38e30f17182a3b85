"""Layer 6: what goes out of a run: run folders, datasets, sound files, USD stages, renders, plots,
the paper's report and the MJCF export."""
