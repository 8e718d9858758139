"""The plant: power-system time-domain simulation publishing /clock, PMU streams and fault events."""
