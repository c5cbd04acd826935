"""The grammars (.mx, KeYmaera X archives, mapping expressions), shipped as package data."""
