"""Stage package tracks."""
