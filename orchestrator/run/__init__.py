"""One run of a protocol: starting it (the protocol, the schedule, the session folder, the
devices, the signal handlers), the real rig around it, the real-time request from the command
line to its threads, and the Orchestrator with its state machine and the mixins that write
its end and catch faults in plug-in code. Never imports the simulation (an import contract)."""
