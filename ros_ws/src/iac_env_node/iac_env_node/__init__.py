"""Environment participant of the in-air-capturing simulation (README.md: parameters and topics)."""
