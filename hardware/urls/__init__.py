"""pyserial URL handlers (``protocol_<scheme>`` modules) for the emulated devices."""
