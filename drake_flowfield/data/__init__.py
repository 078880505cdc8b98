"""The data layer: demonstration files, the bundled letters, pen strokes, the LASA loader (no Drake)."""
