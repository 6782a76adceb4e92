"""Overhead-camera stand-in: noisy 1 Hz pose fixes from ground truth."""
