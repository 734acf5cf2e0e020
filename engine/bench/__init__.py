"""engine.bench."""
