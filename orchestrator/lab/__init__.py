"""Integration with the lab's other recordings: Lab Streaming Layer streams and markers
(``orchestrator.lab.lsl``) and the MCAP export (``orchestrator.lab.export_mcap``).

Both need an optional extra (``pip install 'handshake-orchestrator[lsl]'`` / ``[mcap]``); the
modules here import ``pylsl`` and ``mcap`` only when a run or an export asks for them.
"""
