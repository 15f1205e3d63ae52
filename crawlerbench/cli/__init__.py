"""Command-line interface: one small module per command, registered in app.py."""
