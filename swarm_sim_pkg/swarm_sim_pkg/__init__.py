"""Simulator, radio channel, recorder and experiment runner for the swarm stack."""
