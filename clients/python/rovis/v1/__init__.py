"""Generated from proto/rovis/v1 at build time (setup.py); nothing here is committed but this file."""
