"""One node per damping controller: applies q after an injected latency, heartbeats."""
