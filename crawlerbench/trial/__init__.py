"""trial layer."""
