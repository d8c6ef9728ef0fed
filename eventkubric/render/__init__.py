"""Stage package render."""
