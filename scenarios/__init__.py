"""Scenario files, their schema and loader."""
