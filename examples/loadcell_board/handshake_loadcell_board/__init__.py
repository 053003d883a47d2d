"""A load-cell force sensor for handshake: an HX711 amplifier on an Arduino, as a plug-in
package (docs/devices.md). The kind is ``handshake_loadcell_board.kind:KIND``."""

__version__ = "0.1.0"
