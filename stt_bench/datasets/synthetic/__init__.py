"""Procedural synthetic surgical sequences (stt-synth presets) and real-image stills."""
