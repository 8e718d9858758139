"""Scripted experiments (closed-loop runs, delay sweeps, paper tables) and their reports."""
