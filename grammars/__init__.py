"""The .mx grammar, shipped as package data."""
