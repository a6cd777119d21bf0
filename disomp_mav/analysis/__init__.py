"""Reading telemetry logs back: what each UAV did, what each link carried and lost."""
