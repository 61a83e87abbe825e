"""Make pyserial's serial_for_url() find helisnake's URL handlers (import for effect)."""
import serial

if "helisnake.urlhandler" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("helisnake.urlhandler")
