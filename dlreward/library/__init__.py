"""Scaling functions shipped with dlreward (`import "scalings.mx";`)."""
