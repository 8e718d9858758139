"""Datasets of Total Action over (operating condition, fault, combination): format and generation."""
