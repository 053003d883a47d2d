"""One module per ``handshake`` sub-command."""
