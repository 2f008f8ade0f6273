"""The acquisition hub: device reader threads, fan-out to display, recorder and live engine."""
