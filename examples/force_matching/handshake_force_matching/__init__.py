"""An example handshake plug-in: the ``force_matching`` phase kind and the ``lead_then_follow``
controller type. docs/plugins.md in the handshake repository walks through it."""
