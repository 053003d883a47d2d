"""The facts every layer may use, each in one place: the exit codes, the error a session start
ends with, the participant-id rule and every seed the project derives. Imports nothing else of
the orchestrator."""
