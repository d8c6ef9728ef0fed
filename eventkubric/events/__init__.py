"""Stage package events."""
