"""Runs the Total-Action surrogate on the fault-clear trigger and switches the DCs."""
