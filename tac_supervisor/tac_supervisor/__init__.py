"""Aligns PMU streams into frames and repairs dropped, late and asynchronous samples."""
