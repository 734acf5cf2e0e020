"""The interactive apps (desktop, VR) and the browser viewer."""
