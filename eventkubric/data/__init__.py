"""Stage package data."""
