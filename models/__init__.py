"""The shipped .mx models (formula (1) of the paper and two more), as package data."""
