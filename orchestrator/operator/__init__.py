"""The operator terminal: display, key reader, prompts, and the one input interface."""
