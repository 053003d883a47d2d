"""fsr package."""
